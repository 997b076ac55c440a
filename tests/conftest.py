"""Test-wide settings: off-screen rendering, few threads, deterministic seeds, and the `device` fixture.

Shared builders (cuboids, a prepared dataset writer, `assert_close`) are in tests/common.py."""

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
os.environ.setdefault("PYVISTA_JUPYTER_BACKEND", "static")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402


@pytest.fixture(params=["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(),
                                                                            reason="no CUDA device"))])
def device(request) -> str:
    """The torch device a geometry or loss test runs on: always the CPU, and CUDA when one is present."""
    return request.param


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    np.random.seed(0)
    yield
