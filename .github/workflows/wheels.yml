# How the native solver wheel is built for the other platforms (not run on this project's
# CI machine, which is Linux x64). The library is plain C ABI loaded with ctypes, so one
# wheel per platform (py3-none-<platform>) serves Blender 4.5 (Python 3.11) and 5.1+ (3.13).
name: native-wheels
on: [workflow_dispatch]
jobs:
  build:
    strategy:
      matrix:
        include:
          - os: ubuntu-latest      # manylinux_2_28 image: older glibc than a dev machine
            container: quay.io/pypa/manylinux_2_28_x86_64
          - os: windows-latest     # needs MSVC on PATH (ilammy/msvc-dev-cmd)
          - os: macos-14           # arm64
          - os: macos-13           # x86_64
    runs-on: ${{ matrix.os }}
    container: ${{ matrix.container }}
    steps:
      - uses: actions/checkout@v4
      - uses: ilammy/msvc-dev-cmd@v1
        if: runner.os == 'Windows'
      - run: python3 native/build_wheel.py --out wheelhouse
      - uses: actions/upload-artifact@v4
        with:
          name: wheel-${{ matrix.os }}
          path: wheelhouse/*.whl
