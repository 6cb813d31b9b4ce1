"""The explorer's 3-D view: Drake's Meshcat playing the push-off and the flight to the
apex of the latest jump (``drake-jump explore --meshcat``).

One Meshcat server (on its own ephemeral port of localhost) shows the jump of the last
change of any tab; the page embeds its viewer. Recording and publishing a replay takes
tens of milliseconds, so it runs in a thread of its own that always takes the latest
jump (older ones waiting are dropped): a change shows its numbers and charts first.
"""

from __future__ import annotations

import logging
import threading

import numpy as np

from drake_jump.explorer.engine import ExploreState, JumpEngine, JumpView
from drake_jump.model.skeleton import GRAVITY
from drake_jump.sim.diagram import build_replay_diagram

SLOW_MOTION = 4.0
FRAMES_PER_SECOND = 30.0
REPETITIONS = 10_000


def replay_frames(view: JumpView) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(shown time s, plant positions (n, 4), whole-body translation (x, z) (n, 2)) of a
    replay: the recorded push-off, then the flight rigid in the take-off posture with the
    CM on its ballistic path to the apex."""
    t_to = float(view.time[-1])
    vx, vz = view.takeoff_cm_velocity_m_s
    t_end = t_to + max(vz, 0.0) / GRAVITY
    count = int(np.ceil(t_end * SLOW_MOTION * FRAMES_PER_SECOND)) + 1
    shown = np.linspace(0.0, t_end * SLOW_MOTION, count)
    model_time = np.minimum(shown / SLOW_MOTION, t_end)
    push = np.minimum(model_time, t_to)
    q = np.stack([np.interp(push, view.time, view.q[:, j]) for j in range(4)], axis=1)
    tau = np.maximum(model_time - t_to, 0.0)
    offset = np.stack([vx * tau, vz * tau - 0.5 * GRAVITY * tau**2], axis=1)
    return shown, q, offset


class MeshcatView:
    """A Meshcat server replaying the latest jump; :meth:`show` from any thread."""

    def __init__(self, engine: JumpEngine, state: ExploreState) -> None:
        self.engine = engine
        self._replays: dict[tuple, object] = {}
        self._latest: JumpView | None = None
        self._wake = threading.Condition()
        self._closed = False
        self.shown = 0
        self._ready = threading.Event()
        self.url = ""
        self._error: BaseException | None = None
        # Meshcat is used from the thread that made it only: this one's
        self._thread = threading.Thread(target=self._run, name="meshcat", daemon=True)
        self._thread.start()
        self._ready.wait(60)
        if self._error is not None:
            raise self._error
        self.show(engine.jump(state))

    def show(self, view: JumpView) -> None:
        """Replay ``view`` as soon as the thread is free (a newer call replaces it)."""
        with self._wake:
            self._latest = view
            self._wake.notify()

    def _start(self) -> None:
        from pydrake.geometry import Meshcat, MeshcatParams

        log = logging.getLogger("drake")
        level = log.level
        log.setLevel(max(level, logging.WARNING))
        try:
            self.meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
        finally:
            log.setLevel(level)
        self.url = self.meshcat.web_url()

    def _run(self) -> None:
        try:
            self._start()
        except BaseException as err:
            self._error = err
            return
        finally:
            self._ready.set()
        try:
            self._serve()
        finally:
            import gc

            self._replays = {}
            self.meshcat.Delete()
            self.meshcat.DeleteRecording()
            del self.meshcat
            gc.collect()  # the diagrams' cycles: Meshcat must end in the thread that made it

    def _serve(self) -> None:
        while True:
            with self._wake:
                while self._latest is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                view, self._latest = self._latest, None
            try:
                self._publish(view)
                self.shown += 1
            except Exception as err:  # the 3-D view is extra: the page goes on
                logging.getLogger("drake_jump").warning("meshcat view: %s", err)

    def _replay(self, state: ExploreState):
        from pydrake.geometry import Box, Rgba
        from pydrake.math import RigidTransform

        key = (state.parameter_set, state.one_leg)
        if key not in self._replays:
            params = self.engine.skeleton(state).parameters
            self.meshcat.Delete()
            replay = build_replay_diagram(params, self.meshcat, 1.0 / FRAMES_PER_SECOND)
            self.meshcat.SetObject("floor", Box(1.6, 0.8, 0.01), Rgba(0.8, 0.8, 0.8, 1.0))
            self.meshcat.SetTransform("floor", RigidTransform([0.1, 0.0, -0.005]))
            self.meshcat.SetCameraPose(np.array([0.4, -3.2, 1.1]), np.array([0.1, 0.0, 0.8]))
            self._replays = {key: (replay, replay.diagram.CreateDefaultContext())}
        return self._replays[key]

    def _publish(self, view: JumpView) -> None:
        from pydrake.geometry import MeshcatVisualizerParams
        from pydrake.math import RigidTransform

        if not len(view.time):
            return
        replay, context = self._replay(view.state)
        shown, q, offset = replay_frames(view)
        plant = replay.plant
        plant_context = plant.GetMyMutableContextFromRoot(context)
        self.meshcat.DeleteRecording()
        recording = replay.visualizer.StartRecording(False)
        recording.set_repetitions(REPETITIONS)
        root = MeshcatVisualizerParams().prefix
        for k, t in enumerate(shown):
            context.SetTime(float(t))
            plant.SetPositions(plant_context, q[k])
            replay.diagram.ForcedPublish(context)
            recording.SetTransform(
                recording.frame(float(t)), root, RigidTransform([offset[k, 0], 0.0, offset[k, 1]])
            )
        replay.visualizer.StopRecording()
        replay.visualizer.PublishRecording()

    def close(self) -> None:
        """Stop the thread and the Meshcat server."""
        with self._wake:
            self._closed = True
            self._wake.notify()
        self._thread.join(10)
