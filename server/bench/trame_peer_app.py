"""The peer of ``python -m server bench peer``: trame's VtkRemoteView showing a PLY mesh.

Run by the bench with a Python that has trame 4, trame-vtk and VTK (a side environment, never
the project's: ``--trame-python``); this file imports nothing of the project. The view is
server-side rendering (VTK, offscreen on EGL: llvmpipe here, as ours), images streamed to the
browser by trame-vtk's image delivery, ``interactive_ratio`` 0.5 (half-size images while the user
drags, full size at rest; the same trade our interactive tier makes), one sample a pixel
(``--multisamples``, VTK's default being 8), the car framed about as our page frames it.

    python trame_peer_app.py --ply car.ply --port 8123 [--multisamples 0]

``--width`` / ``--height`` are accepted and not applied: the remote view sizes the render window
from the browser's view, which fills the window (the bench opens it at the size of our page's
canvas). A size set here first kept the view from ever taking the mouse: its camera never moved.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # headless, like ours

from trame.app import get_server  # noqa: E402
from trame.ui.html import DivLayout  # noqa: E402
from trame.widgets import vtk as vtk_widgets  # noqa: E402
from vtkmodules.vtkInteractionStyle import vtkInteractorStyleTrackballCamera  # noqa: E402, F401
from vtkmodules.vtkIOPLY import vtkPLYReader  # noqa: E402
from vtkmodules.vtkRenderingCore import (  # noqa: E402
    vtkActor,
    vtkPolyDataMapper,
    vtkRenderer,
    vtkRenderWindow,
    vtkRenderWindowInteractor,
)

import vtkmodules.vtkRenderingOpenGL2  # noqa: E402, F401  # the OpenGL backend


def build_window(ply: str, multisamples: int = 0) -> vtkRenderWindow:
    """The peer's scene: the car read from ``ply``, lit by VTK's default light, in an offscreen
    render window of ``multisamples`` MSAA samples with a trackball-camera interactor."""
    reader = vtkPLYReader()
    reader.SetFileName(ply)
    mapper = vtkPolyDataMapper()
    mapper.SetInputConnection(reader.GetOutputPort())
    actor = vtkActor()
    actor.SetMapper(mapper)
    actor.GetProperty().SetColor(0.75, 0.76, 0.78)
    actor.GetProperty().SetSpecular(0.6)
    actor.GetProperty().SetSpecularPower(40)
    renderer = vtkRenderer()
    renderer.AddActor(actor)
    renderer.SetBackground(0.2, 0.2, 0.22)
    window = vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.AddRenderer(renderer)
    # VTK's default is 8x MSAA, an expensive thing on llvmpipe: the peer draws as many samples as our
    # interactive frames do (one a pixel) unless told otherwise
    window.SetMultiSamples(multisamples)
    interactor = vtkRenderWindowInteractor()
    interactor.SetRenderWindow(window)
    interactor.GetInteractorStyle().SetCurrentStyleToTrackballCamera()
    # The image delivery renders; the interactor must not render as well on every mouse event (what
    # trame-vtk's own push_image switches off, "Disable any double render", and what VTK's web
    # examples do). Left on, each mouse RPC rendered the window synchronously (~0.25 s here), the
    # events queued faster than they were handled, and the asyncio loop, busy with the queue, never
    # ran the animation callback that publishes images: ~0 images while dragging.
    interactor.EnableRenderOff()
    renderer.ResetCamera()
    camera = renderer.GetActiveCamera()
    camera.Azimuth(-40)  # about our page's front three-quarter view, the car filling the view as there
    camera.Elevation(15)
    camera.Zoom(1.7)
    renderer.ResetCameraClippingRange()
    window.Render()
    return window


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ply", required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--interactive-ratio", type=float, default=0.5)
    parser.add_argument("--multisamples", type=int, default=0, help="MSAA samples of the render window (VTK's default: 8)")
    args, _ = parser.parse_known_args()

    window = build_window(args.ply, args.multisamples)
    print(f"vtk {window.GetClassName()} {window.ReportCapabilities().splitlines()[:3]}", flush=True)

    server = get_server(client_type="vue3")
    with DivLayout(server) as layout:
        # fixed at the window's corner: the page's body keeps its default 8 px margin otherwise
        layout.root.style = "position: fixed; left: 0; top: 0; width: 100vw; height: 100vh; margin: 0; padding: 0; overflow: hidden;"
        vtk_widgets.VtkRemoteView(window, interactive_ratio=args.interactive_ratio,
                                  style="width: 100%; height: 100%;")  # fmt: skip
    server.start(port=args.port, host="127.0.0.1", open_browser=False, show_connection_info=False)


if __name__ == "__main__":
    main()
