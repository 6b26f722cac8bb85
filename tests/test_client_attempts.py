"""The clients' send-and-retry core (``corridor.clients.attempts.PlanAttempts``) driven by hand,
without Zenoh: which instance each attempt goes to, when it retries, and what it gives back."""

from __future__ import annotations

from types import SimpleNamespace

import msgspec

from corridor.clients.attempts import MIN_QUERY_S, Answered, Ended, Lost, PlanAttempts
from corridor.schemas.wire import ErrorInfo, PlanReply


class Clock:
    """A clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def zenoh_reply(reply: PlanReply) -> SimpleNamespace:
    """What a Zenoh reply looks like to the client: ``ok`` with a MessagePack payload."""
    payload = SimpleNamespace(to_bytes=lambda: msgspec.msgpack.encode(reply))
    return SimpleNamespace(ok=SimpleNamespace(payload=payload, encoding="application/msgpack"), err=None)


def attempts_over(live: list[str], clock: Clock, wait: float = 5.0) -> tuple[PlanAttempts[PlanReply], list]:
    """PlanAttempts over ``live`` (round robin from the first) and the ``left`` each payload got."""
    lefts: list[float | None] = []

    def choose(exclude):
        rest = [i for i in live if i not in exclude]
        return rest[0] if rest else None

    def payload_for(left):
        lefts.append(left)
        return b"request"

    return PlanAttempts(choose, payload_for, PlanReply, wait, clock=clock), lefts


OK = PlanReply(status="ok", instance="a")
FULL = PlanReply(status="error", error=ErrorInfo(code="overloaded", message="full"))


def test_the_first_attempt_goes_to_a_live_instance_with_the_whole_wait():
    clock = Clock()
    attempts, lefts = attempts_over(["a", "b"], clock)
    step = attempts.start()
    assert step.send is not None and (step.send.attempt, step.send.instance) == (0, "a")
    assert step.send.timeout == 5.0 and lefts == [None]
    done = attempts.on_event(Answered(0, zenoh_reply(OK)))
    assert done.done and done.reply == OK


def test_overloaded_is_asked_again_elsewhere_with_the_time_left_and_kept_as_the_fallback():
    clock = Clock()
    attempts, lefts = attempts_over(["a", "b"], clock)
    attempts.start()
    clock.now += 1.5
    retry = attempts.on_event(Answered(0, zenoh_reply(FULL)))
    assert retry.send is not None and (retry.send.attempt, retry.send.instance) == (1, "b")
    assert lefts == [None, 3.5] and retry.send.timeout == 3.5
    given_up = attempts.on_event(None)  # the retry got nothing within the wait
    assert given_up.done and given_up.reply is not None and given_up.reply.error.code == "overloaded"


def test_overloaded_without_another_instance_is_the_reply():
    attempts, _ = attempts_over(["a"], Clock())
    attempts.start()
    step = attempts.on_event(Answered(0, zenoh_reply(FULL)))
    assert step.done and step.reply.error.code == "overloaded"


def test_a_lost_instance_is_asked_again_elsewhere_once_its_query_ends_then_the_shared_key():
    attempts, _ = attempts_over(["a", "b"], Clock())
    attempts.start()
    assert attempts.on_event(Lost("b")).send is None  # not the one asked: keep waiting
    assert attempts.on_event(Lost("a")).send is None  # its query is open: a draining a still answers
    shared = attempts.on_event(Ended(0))  # it ended without a reply (killed): the shared key
    assert shared.send is not None and (shared.send.attempt, shared.send.instance) == (1, None)
    again = attempts.on_event(Ended(1))  # nobody served the shared key either: one more instance
    assert again.send is not None and (again.send.attempt, again.send.instance) == (2, "b")
    finished = attempts.on_event(Ended(2))
    assert finished.done and finished.reply is None  # no usable reply: the client builds the error
    assert attempts.unreachable()


def test_without_a_known_instance_the_shared_key_is_asked_twice_at_most():
    attempts, _ = attempts_over([], Clock())
    first = attempts.start()
    assert first.send is not None and first.send.instance is None
    second = attempts.on_event(Ended(0))
    assert second.send is not None and second.send.instance is None
    assert attempts.on_event(Ended(1)).done


def test_a_query_gets_a_short_timeout_at_least():
    attempts, _ = attempts_over(["a"], Clock(), wait=0.0)
    assert attempts.start().send.timeout == MIN_QUERY_S


def test_no_retry_when_too_little_time_is_left():
    clock = Clock()
    attempts, _ = attempts_over(["a", "b"], clock, wait=1.0)
    attempts.start()
    clock.now += 0.99
    step = attempts.on_event(Ended(0))
    assert step.done and step.reply is None


# -- instances that do not answer (issue 22 item 5) ------------------------------------------------


def suspecting_attempts(live: list[str], clock: Clock, wait: float = 5.0):
    """PlanAttempts over ``live`` that skips and records suspects, as the clients' watch does."""
    suspects: list[str] = []

    def choose(exclude):
        rest = [i for i in live if i not in exclude and i not in suspects]
        return rest[0] if rest else None

    attempts = PlanAttempts(choose, lambda left: b"request", PlanReply, wait, clock=clock, suspect=suspects.append)
    return attempts, suspects


def test_an_instance_key_that_ends_without_a_reply_is_suspect_and_the_retry_asks_the_shared_key():
    clock = Clock()
    attempts, suspects = suspecting_attempts(["fake", "a"], clock)
    assert attempts.start().send.instance == "fake"
    clock.now += 0.003
    retry = attempts.on_event(Ended(0))
    assert suspects == ["fake"]
    assert retry.send is not None and (retry.send.attempt, retry.send.instance) == (1, None)
    done = attempts.on_event(Answered(1, zenoh_reply(OK)))
    assert done.done and done.reply == OK and not attempts.unreachable()


def test_when_nothing_answers_three_quick_queries_then_unreachable():
    clock = Clock()
    attempts, suspects = suspecting_attempts(["f1", "f2", "f3"], clock)
    sent = [attempts.start().send.instance]
    for attempt in range(3):
        clock.now += 0.002
        step = attempts.on_event(Ended(attempt))
        if step.send is not None:
            sent.append(step.send.instance)
    assert sent == ["f1", None, "f2"]  # instance key, shared key, one more instance
    assert step.done and step.reply is None and attempts.unreachable()
    assert suspects == ["f1", "f2"]


def test_a_query_that_ends_at_its_timeout_is_not_silent():
    clock = Clock()
    attempts, suspects = suspecting_attempts(["a", "b"], clock, wait=1.0)
    attempts.start()
    clock.now += 1.0  # the Zenoh query timed out: the instance may have been reached
    step = attempts.on_event(Ended(0))
    assert step.done and step.reply is None and not attempts.unreachable() and suspects == []


def test_a_late_silent_end_keeps_the_round_of_a_reached_instance_a_timeout():
    clock = Clock()
    attempts, _ = suspecting_attempts(["fake", "a"], clock)
    attempts.start()
    attempts.on_event(Ended(0))  # fake: silent, retry on the shared key
    assert attempts.on_event(None).done  # the shared key's instance never answered in time
    assert not attempts.unreachable()


def test_a_dead_instance_whose_end_comes_before_its_loss_is_still_retried_on_another():
    # kill -9: the router ends the query first; the retry on the shared key may still reach the
    # dead instance's queryable, so the loss that follows sends one more attempt elsewhere
    clock = Clock()
    attempts, _ = suspecting_attempts(["a", "b"], clock)
    attempts.start()
    assert attempts.on_event(Ended(0)).send.instance is None
    again = attempts.on_event(Lost("a"))
    assert again.send is not None and (again.send.attempt, again.send.instance) == (2, "b")
    assert attempts.on_event(Answered(2, zenoh_reply(OK))).reply == OK


def test_overloaded_from_the_shared_key_asks_another_instance_once():
    clock = Clock()
    full_b = PlanReply(status="error", instance="b", error=ErrorInfo(code="overloaded", message="full"))
    attempts, _ = suspecting_attempts(["fake", "b", "c"], clock)
    attempts.start()
    attempts.on_event(Ended(0))
    retry = attempts.on_event(Answered(1, zenoh_reply(full_b)))
    assert retry.send is not None and retry.send.instance == "c"  # not b, which is full
    last = attempts.on_event(Answered(2, zenoh_reply(full_b)))
    assert last.done and last.reply.error.code == "overloaded"


def test_suspects_are_skipped_for_a_while_and_believed_again_when_their_token_comes_back():
    from corridor.clients.watch import SUSPECT_S, Suspects

    clock = Clock()
    suspects = Suspects(clock=clock)
    suspects.mark("fake")
    assert suspects.pick(["a", "fake"]) == ["a"]
    assert suspects.pick(["fake"]) == ["fake"]  # nothing else is live: ask it anyway
    clock.now += SUSPECT_S
    assert suspects.pick(["a", "fake"]) == ["a", "fake"]  # expired
    suspects.mark("fake")
    suspects.clear("fake")  # its token was declared again
    assert suspects.current() == set()


def test_the_no_reply_errors_say_unreachable_unknown_plant_or_timeout():
    from corridor.clients.replies import no_reply, unconnected_reply

    assert no_reply(PlanReply, "p", [], 2.0, silent=True).error.code == "unknown_plant"
    silent = no_reply(PlanReply, "p", ["f1", "f2"], 2.0, silent=True).error
    assert silent.code == "unreachable" and silent.field == "plant" and "2 live token(s)" in silent.message
    assert no_reply(PlanReply, "p", ["a"], 2.0).error.code == "timeout"
    off = unconnected_reply(PlanReply, "p", ["tcp/127.0.0.1:7447"]).error
    assert off.code == "unreachable" and "connect: tcp/127.0.0.1:7447" in off.message


def test_a_wildcard_or_empty_plant_id_is_refused_naming_plant():
    import pytest

    from corridor.clients.session import check_plant

    assert check_plant("default") == "default"
    assert check_plant("*") == "*"  # any plant: what the container's health check asks
    for bad in ("**", "$*", "a*", "?", "#", "a/b", "", None):
        with pytest.raises(ValueError, match="plant="):
            check_plant(bad)
    from corridor.clients.client import AsyncPlannerClient, PlannerClient

    for kind in (PlannerClient, AsyncPlannerClient):  # refused before any session is opened
        with pytest.raises(ValueError, match=r"plant='\*\*'"):
            kind("**", connect="tcp/127.0.0.1:9")
