"""Key bindings and the Controls router (no window needed)."""
from vkfusion.viewer.input import Controls, key_action


class _Worker:
    def __init__(self):
        self.paused, self.steps = False, 0

    def toggle_pause(self):
        self.paused = not self.paused

    def request_step(self):
        self.steps += 1


class _Scene:
    def __init__(self):
        self.worker, self.actions, self.drags, self.clicks = _Worker(), [], [], []

    def handle(self, action):
        self.actions.append(action)

    def on_drag(self, dx, dy):
        self.drags.append((dx, dy))

    def on_click(self, x, y):
        self.clicks.append((x, y))

    def on_scroll(self, steps):
        self.actions.append(("scroll", steps))


def test_key_bindings():
    assert [key_action(k) for k in ("space", "n", "r", "m", "s", "c", "q", "escape", "x")] == \
        ["pause", "step", "reset", "mode", "save", "camera", "quit", "quit", None]


def test_controls_route_keys_and_mouse():
    scene = _Scene()
    controls = Controls(scene)
    for key in ("space", "space", "n", "n", "r", "m", "s", "c", "x"):
        controls.key(key)
    assert scene.worker.paused and scene.worker.steps == 2
    assert scene.actions == ["reset", "mode", "save", "camera"]
    controls.press(10, 10)
    controls.move(15, 12)
    controls.release(15, 12)
    controls.press(40, 30)
    controls.release(40, 30)
    controls.scroll(1.0)
    assert scene.drags == [(5, 2)] and scene.clicks == [(40, 30)] and scene.actions[-1] == ("scroll", 1.0)
    assert not controls.quit
    controls.key("q")
    assert controls.quit
