"""The controller's one call at a time (service_call.OneCallAtATime), with a fake client."""

from ilc_controller.service_call import OneCallAtATime


class FakeFuture:
    def __init__(self):
        self.callbacks, self.value = [], None

    def add_done_callback(self, callback):
        self.callbacks.append(callback)

    def result(self):
        return self.value

    def answer(self, value):
        self.value = value
        for callback in self.callbacks:
            callback(self)


class FakeClient:
    srv_name = "fake"

    def __init__(self, ready=True):
        self.ready, self.futures = ready, []

    def service_is_ready(self):
        return self.ready

    def call_async(self, request):
        self.futures.append(FakeFuture())
        return self.futures[-1]


def test_the_first_answer_ends_the_call_and_a_late_one_is_ignored():
    now = [0.0]
    calls, answers, silent = OneCallAtATime(clock=lambda: now[0]), [], []
    client = FakeClient()
    calls.start(client, "request", 10.0, answers.append, lambda: silent.append(True))
    assert len(client.futures) == 1           # sent at once when the service is ready
    now[0] = 5.0
    calls.poll()
    assert len(client.futures) == 2           # asked again while silent
    client.futures[1].answer("second")
    client.futures[0].answer("first, late")
    assert answers == ["second"] and not silent


def test_a_silent_service_times_out_and_a_cancelled_call_never_answers():
    now = [0.0]
    calls, answers, silent = OneCallAtATime(clock=lambda: now[0]), [], []
    client = FakeClient(ready=False)
    calls.start(client, "request", 1.0, answers.append, lambda: silent.append(True))
    assert not client.futures                 # not ready: nothing sent yet
    now[0] = 2.0
    calls.poll()
    assert silent == [True] and not answers
    client.ready = True
    calls.start(client, "again", 1.0, answers.append, lambda: silent.append(True))
    calls.cancel()
    client.futures[0].answer("after the cancel")
    now[0] = 9.0
    calls.poll()
    assert not answers and silent == [True]
