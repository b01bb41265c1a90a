# Binary wheels for PyPI, the Grasshopper user objects and the Yak package for Rhino.
#
#   wheels:  cibuildwheel (configured in pyproject.toml [tool.cibuildwheel]) on one runner per
#            platform, each building its own architecture natively and running the test suite on
#            every built wheel: CPython 3.9-3.13 for win_amd64, macOS x86_64 and arm64,
#            manylinux x86_64 and aarch64. Portable instruction set (PNEUFORM_NATIVE=OFF).
#   sdist:   the source distribution.
#   ghuser:  the .ghuser files built from src/compas_pneuform/interop/components with the COMPAS
#            componentizer (Windows only), packed with yak/manifest.yml into a .yak package.
#   publish: on a version tag, the wheels and the sdist to PyPI (trusted publishing).
name: wheels

on:
  push:
    branches: [main]
    tags: ["v*"]
  pull_request:
  workflow_dispatch:

jobs:
  wheels:
    name: wheels ${{ matrix.platform }} ${{ matrix.arch }}
    runs-on: ${{ matrix.os }}
    strategy:
      fail-fast: false
      matrix:
        include:
          - { os: windows-latest, platform: windows, arch: AMD64 }
          - { os: macos-13, platform: macos, arch: x86_64 }
          - { os: macos-14, platform: macos, arch: arm64 }
          - { os: ubuntu-latest, platform: linux, arch: x86_64 }
          - { os: ubuntu-24.04-arm, platform: linux, arch: aarch64 }
    steps:
      - uses: actions/checkout@v4
      - uses: pypa/cibuildwheel@v2.23.3
        env:
          CIBW_PLATFORM: ${{ matrix.platform }}
          CIBW_ARCHS: ${{ matrix.arch }}
        with:
          output-dir: wheelhouse
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-${{ matrix.platform }}-${{ matrix.arch }}
          path: wheelhouse/*.whl

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
      - run: pipx run build --sdist
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist/*.tar.gz

  ghuser:
    name: Grasshopper user objects and Yak package
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.9"
      - uses: NuGet/setup-nuget@v2
      - name: Install pythonnet (the componentizer for CPython components runs on it)
        run: python -m pip install pythonnet
      - name: Build the .ghuser files
        uses: compas-dev/compas-actions.ghpython_components@v5
        with:
          source: src/compas_pneuform/interop/components
          target: build/yak/components
          interpreter: python3
      - name: Pack the Yak package
        shell: pwsh
        run: |
          Invoke-WebRequest -Uri https://files.mcneel.com/yak/tools/latest/yak.exe -OutFile build/yak.exe
          Copy-Item yak/manifest.yml build/yak/manifest.yml
          Copy-Item src/compas_pneuform/interop/components/Pf_Materialise/icon.png build/yak/icon.png
          Push-Location build/yak
          ../yak.exe build --platform win
          Pop-Location
          Get-ChildItem build/yak/*.yak
      - uses: actions/upload-artifact@v4
        with:
          name: yak
          path: |
            build/yak/*.yak
            build/yak/components/*.ghuser

  publish:
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [wheels, sdist]
    runs-on: ubuntu-latest
    environment: pypi
    permissions:
      id-token: write
    steps:
      - uses: actions/download-artifact@v4
        with:
          path: dist
          merge-multiple: true
          pattern: "{wheels-*,sdist}"
      - uses: pypa/gh-action-pypi-publish@release/v1
