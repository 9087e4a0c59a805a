"""The controller's realtime timer placement, with a stand-in node (no DDS)."""

from collidability_ros.nodes.control_timer import ControlTimer
from collidability_ros.nodes.timing import TickPlacer

PERIOD = 1_000_000  # [ns]
T0 = 1_797_000_000 * 10**9


class Timer:
    def __init__(self, period_s, callback):
        self.period_s, self.callback, self.destroyed = period_s, callback, False


class FakeNode:
    """The node API a ControlTimer uses: timers and a logger."""

    def __init__(self):
        self.timers: list[Timer] = []
        self.logged: list[str] = []

    def create_timer(self, period_s, callback):
        self.timers.append(Timer(period_s, callback))
        return self.timers[-1]

    def destroy_timer(self, timer):
        timer.destroyed = True

    def get_logger(self):
        return self

    def info(self, text):
        self.logged.append(text)

    def live(self):
        return [t for t in self.timers if not t.destroyed]


def feed(timer: ControlTimer, n: int, delay_ns: int = 100_000) -> None:
    for k in range(n):
        stamp = T0 + k * PERIOD
        timer.add_state(stamp, stamp + delay_ns)


def test_unplaced_the_control_timer_runs_from_the_start():
    node, ticks = FakeNode(), []
    timer = ControlTimer(node, 1000.0, lambda: ticks.append(1), placed=False)
    assert [t.period_s for t in node.live()] == [1e-3]
    feed(timer, TickPlacer.SAMPLES)
    timer.check(T0, T0 + 10 * PERIOD)
    assert len(node.timers) == 1 and node.logged == []


def test_placed_the_timer_starts_after_enough_states_and_ticks_at_once():
    node, ticks = FakeNode(), []
    timer = ControlTimer(node, 1000.0, lambda: ticks.append(1), placed=True)
    feed(timer, TickPlacer.SAMPLES - 1)
    assert node.timers == []
    feed(timer, 1)  # the last sample: a one-shot timer to the placed phase
    (align,) = node.timers
    assert 0.0 < align.period_s <= 1e-3 and node.logged == [
        'control ticks 250 us after the state stamps'
    ]
    feed(timer, 5)  # more states do not place it again
    assert len(node.timers) == 1
    align.callback()
    assert align.destroyed and ticks == [1]
    (control,) = node.live()
    assert control.period_s == 1e-3 and control.callback is not None


def test_ticks_off_their_place_restart_the_timer():
    node, ticks = FakeNode(), []
    timer = ControlTimer(node, 1000.0, lambda: ticks.append(1), placed=True)
    feed(timer, TickPlacer.SAMPLES)
    node.timers[0].callback()
    control = node.live()[0]
    late = 400_000  # every state 0.4 ms older at the ticks than placed
    for k in range(TickPlacer.SAMPLES // 2):
        stamp = T0 + k * PERIOD
        timer.check(stamp, stamp + 250_000 + late)
    assert control.destroyed
    (restart,) = node.live()  # a one-shot timer to the corrected phase
    assert 0.0 < restart.period_s <= 1e-3
    restart.callback()
    assert restart.destroyed and ticks == [1, 1]
    (again,) = node.live()
    assert again.period_s == 1e-3
