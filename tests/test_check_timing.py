"""Timing (S codes): timer periods and phases."""

from __future__ import annotations

from flowlib import composite_h, drawing, found, good_program, program, run, standard_drawing

from blocks import Diagnostic
from blocks._check import _timing
from blocks.build import Drawing
from blocks.model import AttributeDecl, DeviceTypeDecl, Document


def timing(doc: Document) -> list[Diagnostic]:
    return run(doc, _timing)


def timer_program(
    period: str, phase: str = "0.0", attributes: tuple[AttributeDecl, ...] = ()
) -> Document:
    """A timer `tm` drives `af`."""
    dr = good_drawing()
    dr.timer(period, phase, id="tm")
    dr.action("f", id="af")
    dr.flow("tm", "event", "af")
    return program(dr, attributes=attributes)


def attr(name: str, value: str | None, type: str = "REAL") -> AttributeDecl:
    return AttributeDecl(id=f"a-{name}", name=name, type=type, value=value)


def one(doc: Document) -> tuple[str, str | None, str | None]:
    (d,) = timing(doc)
    return d.code, d.ref.element, d.ref.port


def test_good_program_has_no_diagnostics() -> None:
    assert timing(good_program()) == []


def test_valid_timers() -> None:
    for period, phase in (("0.02", "0.0"), ("0.001", "0.005"), ("2.0 * tick", "tick")):
        assert timing(timer_program(period, phase)) == [], (period, phase)


def test_syntax_error_in_a_period() -> None:
    (d,) = timing(timer_program("0.02 +"))
    assert (d.code, d.ref.element, d.ref.port) == ("S001", "tm", "period")
    assert d.ref.span is not None


def test_period_must_be_real() -> None:
    assert one(timer_program("20")) == ("S002", "tm", "period")
    assert one(timer_program("0.02", "TRUE")) == ("S002", "tm", "phase")


def test_period_must_be_constant() -> None:
    assert one(timer_program("v")) == ("S003", "tm", "period")
    assert one(timer_program("0.02", "NOW()")) == ("S003", "tm", "phase")


def test_period_must_be_positive() -> None:
    assert one(timer_program("0.0")) == ("S004", "tm", "period")
    assert one(timer_program("-0.02")) == ("S004", "tm", "period")


def test_phase_must_not_be_negative() -> None:
    assert one(timer_program("0.02", "-0.001")) == ("S005", "tm", "phase")


def test_period_must_be_a_multiple_of_the_tick() -> None:
    assert one(timer_program("0.0015")) == ("S006", "tm", "period")
    assert one(timer_program("0.0005")) == ("S006", "tm", "period")
    # A finer tick makes it fine.
    assert timing(timer_program("0.0015", attributes=(attr("tick", "0.0005"),))) == []


def test_phase_must_be_a_multiple_of_the_tick() -> None:
    assert one(timer_program("0.02", "0.0105")) == ("S007", "tm", "phase")


def test_rounding_is_tolerated() -> None:
    # 0.1 / 0.001 is not exactly 100 in binary floating point.
    assert timing(timer_program("0.1", "0.3")) == []
    assert timing(timer_program("0.07", attributes=(attr("tick", "0.01"),))) == []


def test_period_from_an_attribute() -> None:
    assert timing(timer_program("T_loop", attributes=(attr("T_loop", "0.02"),))) == []
    assert one(timer_program("T_loop", attributes=(attr("T_loop", "0.0125"),))) == (
        "S006",
        "tm",
        "period",
    )


def test_tick_must_be_positive() -> None:
    diags = timing(timer_program("0.02", attributes=(attr("tick", "0.0"),)))
    assert found(diags) == {("S008", "a-tick")}


# ---- timers of functions and device types, and their instances -----------------------


def with_h(t_h_default: str | None, **settings: str) -> Document:
    h = composite_h()
    h.attributes = [attr("T_h", t_h_default)]
    dr = drawing()
    dr.inst("h", "H", id="h", **settings)
    dr.start(id="start")
    dr.action("h", id="ah")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "ah")
    dr.flow("ah", "done", "t-done")
    doc = program(dr)
    doc.functions = [f if f.name != "H" else h for f in doc.functions]
    return doc


def test_function_timer_is_checked_with_the_default() -> None:
    assert timing(with_h("0.01")) == []
    assert one(with_h("0.0105")) == ("S006", "h-timer", "period")


def test_instance_settings_are_checked_on_the_instance() -> None:
    assert timing(with_h("0.01", T_h="0.03")) == []
    (d,) = timing(with_h("0.01", T_h="0.0035"))
    assert (d.code, d.ref.view, d.ref.element) == ("S006", "df", "h")
    assert [(r.view, r.element) for r in d.related] == [("h-cf", "h-timer")]
    assert one(with_h("0.01", T_h="0.0")) == ("S004", "h", None)


def test_attribute_without_default_is_checked_per_instance_only() -> None:
    assert timing(with_h(None)) == []
    assert one(with_h(None, T_h="0.0015")) == ("S006", "h", None)


def test_device_settings_are_checked_on_the_device() -> None:
    srv = drawing("srv-df", "srv-cf")
    srv.inst("pi", "F", id="pi")
    srv.start(id="srv-start")
    srv.parallel("first", id="srv-par", ids=["srv-p1", "srv-p2"])
    srv.start(id="srv-s1", scope="srv-p1")
    srv.timer("T_servo", id="srv-timer", scope="srv-p1")
    srv.action("pi", id="srv-act", scope="srv-p1")
    srv.start(id="srv-s2", scope="srv-p2")
    srv.body(id="srv-body", scope="srv-p2")
    srv.end(id="srv-e2", scope="srv-p2")
    srv.end(id="srv-end")
    srv.flow("srv-start", "out", "srv-par")
    srv.flow("srv-timer", "event", "srv-act")
    srv.flow("srv-s2", "out", "srv-body")
    srv.flow("srv-body", "out", "srv-e2")
    srv.flow("srv-par", "done", "srv-end")
    servo = DeviceTypeDecl(
        id="dt-Servo",
        name="Servo",
        attributes=[attr("T_servo", "0.02")],
        implementation=srv.implementation(),
    )
    dr = good_drawing()
    dr.device("xAxis", "Servo", id="xAxis", used=False)
    dr.device("yAxis", "Servo", id="yAxis", used=False, T_servo="0.0125")
    doc = program(dr, device_types=[servo])
    (d,) = timing(doc)
    assert (d.code, d.ref.view, d.ref.element) == ("S006", "df", "yAxis")
    assert [r.element for r in d.related] == ["srv-timer"]


def good_drawing() -> Drawing:
    """The standard data flow; start → terminal done."""
    dr = standard_drawing()
    dr.start(id="start")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "t-done")
    return dr
