"""Typed settings of the scene sections ``settings.fit``, ``settings.simulate`` and
``settings.materialise``: defaults, validation with the key named, built from a scene.

A section is a dataclass; :meth:`Settings.from_scene` checks every given key (an unknown key, or a
value not of the kind of its default, raises :class:`~compas_pneuform.errors.SceneError` naming
``settings.<section>.<key>``) and fills in the defaults. Lengths given as fractions of the span say
so; everything else is SI (m, N, Pa).
"""

from dataclasses import asdict, dataclass, fields

from ..errors import SceneError

__all__ = ["FIT_DEVIATION_TOL", "FitSettings", "MaterialiseSettings", "Settings", "SimulateSettings"]

#: Default ``settings.fit.deviation_tol`` of a scene: a fit stops, converged, once every vertex is
#: within this fraction of the span of the target (1e-4: 1.4 mm on a 14 m vault).
FIT_DEVIATION_TOL = 1e-4


def check_value(name, value, default):
    """A setting must have the kind of its default (number, flag, text or pair); numbers finite."""
    if default is None:
        return
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 10 ** 9
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) <= 1e300
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif isinstance(default, (tuple, list)):
        ok = isinstance(value, (tuple, list)) and len(value) == len(default) and all(
            v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= 1e300) for v in value)
    else:
        ok = True
    if not ok:
        raise SceneError("{}: expected a value like {!r}, got {!r}".format(name, default, value))


@dataclass
class Settings:
    """Base of the setting sections; ``section`` is the scene key under ``settings``."""

    section = ""
    flag_or_list = ()
    any_kind = ()  # checked by validate() only

    @classmethod
    def from_scene(cls, scene, overrides=None):
        """The section's settings from ``scene.settings[section]`` (and ``overrides``), checked."""
        given = dict(scene.settings_for(cls.section), **(overrides or {}))
        known = {f.name: f.default for f in fields(cls)}
        for key, value in given.items():
            if key not in known:
                raise SceneError("settings.{}.{}: unknown setting (known: {})".format(
                    cls.section, key, ", ".join(sorted(known))))
            # a flag that may also be a list (of vertex-key polylines) is checked by validate()
            flexible = key in cls.flag_or_list and isinstance(value, (list, tuple)) or key in cls.any_kind
            check_value("settings.{}.{}".format(cls.section, key), value, None if flexible else known[key])
        settings = cls(**given)
        settings.validate()
        return settings

    def validate(self):
        """Checks beyond the kind of each value (none by default)."""

    def as_dict(self):
        return asdict(self)


@dataclass
class FitSettings(Settings):
    """``settings.fit``: options of :func:`compas_pneuform.fit.fit_forcedensities`.

    ``deviation_tol`` is a fraction of the span here (0: fit to stationarity); ``qbounds`` N/m.
    """

    section = "fit"
    objective: str = "surface"
    method: str = "lm"
    maxiter: int = 500
    tol: float = 1e-9
    gtol: float = 1e-6
    deviation_tol: float = FIT_DEVIATION_TOL
    qbounds: tuple = (1e-6, None)
    q0: object = None
    step: object = None


@dataclass
class SimulateSettings(Settings):
    """``settings.simulate``: options of :func:`compas_pneuform.fem.membrane.simulate_membrane`
    (``tol`` relative, ``maxiter`` Newton iterations per load step)."""

    section = "simulate"
    tol: float = 1e-10
    maxiter: int = 50
    load_stepping: bool = True
    raise_on_failure: bool = True
    pressure_model: str = "auto"
    fixed_dofs: object = None
    x0: object = None


@dataclass
class MaterialiseSettings(Settings):
    """``settings.materialise``: the materialisation and grouping stages (see :mod:`compas_pneuform.pipeline`).

    ``bounds`` relative thickness; ``pressure_bounds`` relative to the scene's pressure;
    ``strain_bounds`` of c = 1/r - 1; ``deviation_tol`` a fraction of the span; ``rest_bound`` a
    multiple of (initial strain x mean edge length); ``cable_EA`` N (of the cable-net alternative);
    ``target_ratio`` the fraction of the span within which a stage's max deviation ``met`` the
    target (reports' ``met``); ``taut_weight`` the weight of the taut penalty and ``taut_pretension``
    (Pa) its pretension (see :mod:`compas_pneuform.materialise.problem`).

    Stopping criterion of the L-BFGS-B stages (besides ``deviation_tol`` and L-BFGS-B's own
    ``tol``): a stage is converged once its best objective fell by at most ``change_tol`` of its
    value over the last ``change_window`` iterations (0 switches the test off). A stage that
    reaches its iteration limit (``maxiter``, ``norm_maxiter``, ``grouped_maxiter``) first is not
    converged (docs/method.md, "Stopping criterion"). ``rung_tol`` (default 0: off): the eq 18
    stage and the rungs of the exponent ladder below ``norm``, which only start the next rung,
    also stop (converged, criterion ``"rung"``) once their max deviation fell by at most this
    fraction over the last ``change_window`` iterations. ``precondition`` (default true): each
    per-face L-BFGS-B stage (the eq 18 stage and the rungs of the exponent ladder; not the grouped
    stage) scales its variables by the square root of their Gauss-Newton diagonal at its start
    (docs/method.md, "Preconditioning"; false: the unscaled variables of earlier versions).

    Coarse to fine (:mod:`compas_pneuform.workflow.multilevel`): with ``coarse_to_fine`` (default
    true) a target that is a coarser mesh subdivided once ("quad" scheme, exactly: each new vertex
    at its edge's midpoint or its face's centroid), the coarser mesh having at least
    ``coarse_faces`` faces, is first fitted and materialised on that coarser mesh (itself
    recursively); the fine fit starts from its force densities and the fine per-face stage from
    its thicknesses, r, p, rest shape and cables, with the last exponent of the ladder only.
    With ``coarse_finish`` (default true) that fine stage also stops, converged (criterion
    ``"coarse_deviation"``), as soon as its max deviation is no worse than the coarser level's
    converged per-face result, and the grouped stage (``"per_face_deviation"``) as soon as its max
    deviation is no worse than the converged fine per-face stage's: the optimisation happened on
    the coarse mesh, the fine mesh carries it over (false: both run on to the objective-change test).
    Both fine stages start with a short L-BFGS-B step, ``coarse_first_step`` (default 0.01) times
    its own first step (minus the gradient in its variables): near the carried optimum the full
    step left the FEM's equilibrium at 24,576 triangles, each such trial point a failed parameter
    continuation (docs/benchmarks.md, "After: a short first step from the coarse level"); 1: the
    full step.

    Hybrid materialisation (membrane + cables, :mod:`compas_pneuform.materialise.hybrid`):
    ``edge_cables`` (true: every free boundary edge is a cable) and ``crease_cables`` (true: every
    edge whose fitted force exceeds what the thickest membrane carries over its tributary width at
    the upper strain bound, and, when ``crease_angle`` is set (degrees; default None: off), every
    valley crease folding by at least that angle towards the pressure side), each either a flag or
    a list of polylines of vertex keys of the target (each consecutive pair an edge that becomes a cable; ``[]`` none); ``cable_sizes`` the number
    of standard cord sizes of the grouped stage; ``cable_strain`` the working strain at which a
    cable's initial cord carries its fitted force; ``cable_safety_factor`` the working load of a
    cord as its minimum breaking force / this factor (:mod:`compas_pneuform.materialise.catalogue`);
    ``cable_force_weight`` the weight of the term that keeps each cable's force at its fitted force
    (:mod:`compas_pneuform.materialise.problem`; 0: none).

    Ties (:mod:`compas_pneuform.materialise.hybrid`): ``ties`` ``"auto"`` (default: materialise
    without ties, and again with them when the grouped membrane misses ``target_ratio`` after a
    converged per-face stage), true
    (tie every free vertex higher than a tenth of the rise above the lowest support, straight down
    to an anchor at that level), false, or a list of vertex keys to tie; ``tie_range`` the largest
    strain by which the optimiser may shorten a tie's rest length below its start.

    ``free_edges``: how the vertices of a free edge of the target are measured, ``"surface"``
    (default: to the target surface, along which a free edge can slide; the report's
    ``rim_deviation`` says how far it did) or ``"boundary"`` (to the target's boundary:
    :meth:`~compas_pneuform.materialise.MaterialiseProblem.deviation`).
    """

    section = "materialise"
    flag_or_list = ("edge_cables", "crease_cables")
    any_kind = ("ties",)
    bounds: tuple = (0.12, 1.2)
    smoothing: float = 1e-3
    rest: str = "free"
    rest_smoothing: float = 1e-2
    rest_bound: float = 3.0
    method: str = "adjoint"
    maxiter: int = 1000
    grouped_maxiter: int = 1000
    norm: float = 16.0
    norm_maxiter: int = 1000
    popsize: int = 10
    split_collapsed: bool = True
    norm_continuation: bool = True
    percentile: float = 95.0
    objective: str = "surface"
    concrete: str = "dead"
    optimise_pressure: bool = True
    pressure_bounds: tuple = (0.25, 4.0)
    strain_bounds: tuple = (0.002, 0.25)
    cable_EA: float = 1.0e6
    tol: float = 1e-9
    deviation_tol: float = 2e-4
    target_ratio: float = 0.005

    edge_cables: object = True
    crease_cables: object = True
    crease_angle: object = None
    cable_sizes: int = 3
    cable_strain: float = 0.005
    cable_safety_factor: float = 2.5
    cable_force_weight: float = 0.0
    ties: object = "auto"
    tie_range: float = 0.02
    free_edges: str = "surface"
    taut_weight: float = 1000.0
    taut_pretension: float = 1.0e4
    change_tol: float = 1e-3
    change_window: int = 10
    rung_tol: float = 0.0
    precondition: bool = True
    coarse_to_fine: bool = True
    coarse_faces: int = 300
    coarse_finish: bool = True
    coarse_first_step: float = 0.01

    def validate(self):
        if not self.target_ratio > 0:
            raise SceneError("settings.materialise.target_ratio: expected a fraction of the span > 0, got {}".format(
                self.target_ratio))
        for key in self.flag_or_list:
            value = getattr(self, key)
            if not isinstance(value, (bool, list, tuple)):
                raise SceneError("settings.materialise.{}: expected true, false or a list of polylines of vertex keys, "
                                 "got {!r}".format(key, value))
        if self.crease_angle is not None and not (isinstance(self.crease_angle, (int, float))
                                                  and not isinstance(self.crease_angle, bool)
                                                  and 0 < self.crease_angle < 180):
            raise SceneError("settings.materialise.crease_angle: expected a fold in degrees in (0, 180), got {!r}".format(
                self.crease_angle))
        if not (isinstance(self.ties, (bool, list, tuple)) or self.ties == "auto"):
            raise SceneError("settings.materialise.ties: expected \"auto\", true, false or a list of vertex keys, got "
                             "{!r}".format(self.ties))
        if self.free_edges not in ("surface", "boundary"):
            raise SceneError("settings.materialise.free_edges: expected 'surface' or 'boundary', got {!r}".format(
                self.free_edges))
        if not 0 < self.tie_range < 0.5:
            raise SceneError("settings.materialise.tie_range: expected a strain in (0, 0.5), got {!r}".format(self.tie_range))
        if self.cable_sizes < 1:
            raise SceneError("settings.materialise.cable_sizes: expected at least 1, got {}".format(self.cable_sizes))
        if not 0 < self.cable_strain < 0.1:
            raise SceneError("settings.materialise.cable_strain: expected a working strain in (0, 0.1), got {}".format(
                self.cable_strain))
        if not self.cable_safety_factor >= 1:
            raise SceneError("settings.materialise.cable_safety_factor: expected at least 1, got {}".format(
                self.cable_safety_factor))
        lo, hi = self.bounds
        if not 0 < lo < hi:
            raise SceneError("settings.materialise.bounds: expected 0 < lower < upper, got {}".format(self.bounds))
        if self.rest not in ("free", "scaled"):
            raise SceneError("settings.materialise.rest: expected 'free' or 'scaled', got {!r}".format(self.rest))
        if self.method not in ("adjoint", "ga"):
            raise SceneError("settings.materialise.method: expected 'adjoint' or 'ga', got {!r}".format(self.method))
        if not self.cable_force_weight >= 0:
            raise SceneError("settings.materialise.cable_force_weight: expected >= 0, got {!r}".format(
                self.cable_force_weight))
        if self.taut_weight < 0:
            raise SceneError("settings.materialise.taut_weight: expected >= 0, got {!r}".format(self.taut_weight))
        if not 0 <= self.change_tol < 1:
            raise SceneError("settings.materialise.change_tol: expected a fraction in [0, 1), got {!r}".format(
                self.change_tol))
        if not 0 < self.coarse_first_step <= 1:
            raise SceneError("settings.materialise.coarse_first_step: expected a fraction in (0, 1], got {!r}".format(
                self.coarse_first_step))
        if not 0 <= self.rung_tol < 1:
            raise SceneError("settings.materialise.rung_tol: expected a fraction in [0, 1), got {!r}".format(
                self.rung_tol))
        if self.change_window < 1:
            raise SceneError("settings.materialise.change_window: expected at least 1 iteration, got {}".format(
                self.change_window))
        if self.taut_pretension < 0:
            raise SceneError("settings.materialise.taut_pretension: expected >= 0 Pa, got {!r}".format(self.taut_pretension))
