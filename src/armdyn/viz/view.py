"""The robot in the browser with meshcat: the scene and its static HTML export.

The scene is kept in this process by meshcat's own scene tree (:class:`SceneWindow`, a
meshcat window without a server), so exporting static HTML needs no subprocess and no
socket; :mod:`armdyn.viz.server` serves the same scene live on 127.0.0.1.
Mesh paths of a URDF, and the images a mesh names, are resolved inside the robot's own
package folder only (:mod:`armdyn.viz.meshes`).
"""

from __future__ import annotations

import os
import types
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import umsgpack
from lxml import etree

from armdyn.dynamics.simulate import Trajectory, default_pose, simulate
from armdyn.errors import ModelError
from armdyn.files import atomic_write_text
from armdyn.robot.model import Robot, load
from armdyn.viz import framing
from armdyn.viz.meshes import mesh_file

FPS = 30.0  # [1/s], animation frame rate
ROOT = "armdyn"  # meshcat node of the whole robot (turned so that gravity points down)
COM_COLOR = 0x141414  # near-black: no hue, unlike the links
BACKGROUND = ([0.93, 0.93, 0.93], [0.70, 0.70, 0.72])  # top, bottom (neutral greys)


def visual_model(robot: Robot, *, allow_outside_meshes: bool = False) -> pin.GeometryModel:
    """Return the visual GeometryModel of ``robot``, mesh paths checked and made absolute."""
    root = etree.fromstring(
        robot.urdf.encode("utf-8"), etree.XMLParser(resolve_entities=False, no_network=True)
    )
    for mesh in root.iterfind("link/visual/geometry/mesh"):
        mesh.set(
            "filename",
            str(mesh_file(mesh.get("filename", ""), robot.package_dir, allow_outside_meshes)),
        )
    xml = etree.tostring(root, encoding="unicode")
    try:
        return pin.buildGeomFromUrdfString(
            robot.model, xml, pin.GeometryType.VISUAL, package_dirs=[]
        )
    except (ValueError, RuntimeError) as exc:
        raise ModelError(
            f"{robot.source}: visual model: {' '.join(str(exc).split())}", value=robot.source
        ) from None


def _meshcat():
    """Import meshcat without pyzmq's DeprecationWarning about zmq.eventloop."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat  # meshcat: ~0.5 s to import, only for scenes
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


class SceneWindow:
    """A meshcat window that keeps the scene in this process: no server, no socket.

    It drives meshcat's own ZMQWebSocketBridge scene logic directly, so
    :meth:`get_scene` returns exactly meshcat's static HTML (its JS inline).
    """

    def __init__(self) -> None:
        """Create an empty scene."""
        _meshcat()
        # meshcat: ~0.5 s to import, only for scenes
        from meshcat.servers.tree import SceneTree
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        self.bridge = object.__new__(ZMQWebSocketBridge)
        self.bridge.tree, self.bridge.websocket_pool = SceneTree(), set()
        self._replies: list[bytes] = []  # stands in for the server's zmq socket
        self.bridge.zmq_socket = types.SimpleNamespace(send=self._replies.append)
        self.web_url = None

    def _call(self, frames: list[bytes]) -> bytes:
        self.bridge.handle_zmq(frames)
        return self._replies.pop()

    def send(self, command) -> None:
        """Apply a meshcat command (SetObject, SetTransform …) to the scene."""
        data = command.lower()
        reply = self._call([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])
        if reply != b"ok":
            raise RuntimeError(f"meshcat refused {data['type']}: {reply[:200]!r}")

    def get_scene(self) -> str:
        """Return the scene as meshcat's self-contained static HTML."""
        return self._call([b"get_scene"]).decode("utf-8")


class Scene:
    """A robot in a meshcat viewer: its visuals, optional joint frames and COM markers.

    Attributes:
        robot: The robot shown.
        viewer: The meshcat Visualizer holding the scene.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        frames: bool = False,
        com: bool = False,
        allow_outside_meshes: bool = False,
    ) -> None:
        """Build the scene: the robot at its neutral pose, the camera fitted to it."""
        meshcat = _meshcat()
        # meshcat (also through pinocchio.visualize): ~0.5 s to import, only for scenes
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

        self.robot, self.frames, self.com = robot, frames, com
        self.viewer = meshcat.Visualizer(window=SceneWindow())
        self.viewer["/Axes"].set_property("visible", False)
        self.viewer["/Background"].set_property("top_color", BACKGROUND[0])
        self.viewer["/Background"].set_property("bottom_color", BACKGROUND[1])
        self.data = robot.model.createData()
        self.gmodel = visual_model(robot, allow_outside_meshes=allow_outside_meshes)
        self.gdata = self.gmodel.createData()
        offsets = [np.linalg.norm(p.translation) for p in robot.model.jointPlacements]
        tip = [np.linalg.norm(f.placement.translation) for f in robot.model.frames]
        self.reach = max(float(sum(offsets)) + max(tip, default=0.0), 0.2)  # [m], extent
        self.frame([pin.neutral(robot.model)])
        self.joints = range(1, robot.model.njoints)
        self.bodies = [j for j in self.joints if robot.model.inertias[j].mass > 0]
        self.pv = MeshcatVisualizer(robot.model, None, self.gmodel)
        self.pv.initViewer(viewer=self.viewer)
        self.pv.loadViewerModel(rootNodeName=f"{ROOT}/robot")
        size = 0.04 * self.reach  # [m]
        for j in self.bodies if com else ():
            self.viewer[f"{ROOT}/com/{j}"].set_object(
                mg.Sphere(size), mg.MeshPhongMaterial(color=COM_COLOR)
            )
        for j in self.joints if frames else ():
            self.viewer[f"{ROOT}/frames/{j}"].set_object(mg.triad(3 * size))

    def frame(self, configurations: object) -> None:
        """Fit the camera and the grid to the robot over ``configurations`` (rows of q)."""
        framing.frame(self.viewer, ROOT, self.robot, self.gmodel, configurations)

    def placements(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Return the 4×4 placement of every drawn node at ``q`` (in the ROOT frame)."""
        # imports meshcat (~0.5 s), only for scenes
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        model, data = self.robot.model, self.data
        pin.forwardKinematics(model, data, np.asarray(q, float))
        pin.updateGeometryPlacements(model, data, self.gmodel, self.gdata)
        out = {}
        for i, obj in enumerate(self.gmodel.geometryObjects):
            out[self.pv.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = (
                applyScalingOnHomegeneousTransform(self.gdata.oMg[i].homogeneous, obj.meshScale)
            )
        for j in self.bodies if self.com else ():
            T = np.eye(4)
            T[:3, 3] = data.oMi[j].act(model.inertias[j].lever)
            out[f"{ROOT}/com/{j}"] = T
        for j in self.joints if self.frames else ():
            out[f"{ROOT}/frames/{j}"] = data.oMi[j].homogeneous
        return out

    def display(self, q: object) -> None:
        """Place the robot at configuration ``q``."""
        for name, T in self.placements(np.asarray(q, float)).items():
            self.viewer[name].set_transform(T)

    def animate(self, trajectory: Trajectory, fps: float = FPS, play: bool = True) -> None:
        """Add ``trajectory`` (subsampled to ``fps``) as a meshcat animation."""
        from meshcat.animation import Animation  # meshcat: ~0.5 s to import, only for scenes

        traj = trajectory.subsample(fps)
        self.display(traj.q[0])
        anim = Animation(default_framerate=fps)
        for k, q in enumerate(traj.q):
            with anim.at_frame(self.viewer, k) as frame:
                for name, T in self.placements(q).items():
                    frame[name].set_transform(T)
        self.viewer.set_animation(anim, play=play, repetitions=1)

    def static_html(self) -> str:
        """Return meshcat's self-contained static HTML of the scene (JS inline)."""
        return self.viewer.static_html()


def make_scene(
    robot: Robot, q: object | None = None, trajectory: Trajectory | None = None, **options
) -> Scene:
    """Return a :class:`Scene` of ``robot`` at ``q`` or animated along ``trajectory``."""
    scene = Scene(robot, **options)
    if trajectory is not None:
        scene.frame(trajectory.subsample(FPS).q)
        scene.animate(trajectory)
    else:
        q = default_pose(robot) if q is None else q
        scene.frame([q])
        scene.display(q)
    return scene


def write_html(path: str | os.PathLike[str], scene: Scene) -> Path:
    """Write the scene's static HTML to ``path`` atomically; return the path."""
    return atomic_write_text(path, scene.static_html())


def write_free_fall(robot: Robot, folder: str | os.PathLike[str]) -> Path:
    """Write ``<name>_free_fall.html``: ``robot`` released at rest from its default pose."""
    scene = make_scene(robot, trajectory=simulate(robot, "free-fall"), com=True)
    return write_html(Path(folder) / f"{robot.name}_free_fall.html", scene)


def notebook_view(
    robot: object, q: object | None = None, motion: str | None = None, height: int = 400, **options
):
    """Return an IPython-displayable iframe (srcdoc: the static HTML) of ``robot``."""
    robot = load(robot)
    trajectory = simulate(robot, motion, q) if motion else None
    return make_scene(robot, q, trajectory, **options).viewer.render_static(height=height)
