"""C: data-flow connections (blocks/_check/_connections.py)."""

from __future__ import annotations

from checkerlib import (
    composite,
    connect,
    constant,
    device,
    instance,
    one,
    port_node,
    program,
    related_elements,
    run,
    variable,
)

from blocks import Diagnostic
from blocks._check import _connections
from blocks.model import Document


def check(doc: Document) -> list[Diagnostic]:
    return run(_connections, doc)


def clean_program() -> Document:
    """Something of everything, correctly joined."""
    doc = program()
    instance(doc, "s1", "Scale", "S1")
    instance(doc, "s2", "Scale", "S2")
    instance(doc, "h1", "Hold")
    instance(doc, "p1", "Pair")
    instance(doc, "m1", "Move")
    instance(doc, "st", "Stream")
    device(doc, "ax", "Axis", "xAxis")
    constant(doc, "c1", "REAL", 1.0)
    constant(doc, "c2", "REAL", 2.0)
    constant(doc, "goal", "ARRAY 2 OF REAL", [1.0, 2.0])
    variable(doc, "v1", "REAL", "y")
    variable(doc, "v2", "REAL", "state")
    variable(doc, "v3", "ARRAY 2 OF REAL", "pos")
    connect(doc, "k1", "c1", "s1.x")
    connect(doc, "k2", "s1.y", "v1", "h1.x")  # one source, two sinks
    connect(doc, "k3", "h1.state", "v2")
    connect(doc, "k4", "c1", "p1.p.x")  # compressed: p filled field by field
    connect(doc, "k5", "c2", "p1.p.y")
    connect(doc, "k6", "p1.q.x", "s2.x")  # expanded: one field of q
    connect(doc, "k7", "goal", "m1.goal")  # open array: length 2 from the constant
    connect(doc, "k8", "m1.pos", "v3")
    connect(doc, "k9", "ax.x", "st.x")  # device fields take the kind of the connection
    connect(doc, "k10", "st.y", "ax.pos")
    return doc


def test_a_small_correct_program_is_clean() -> None:
    assert check(clean_program()) == []


def test_a_composite_part_is_checked_too() -> None:
    doc = program()
    doc.functions[0].implementation = composite("sc")
    port_node(doc, "px", "x", view="sc.df")
    port_node(doc, "py", "y", view="sc.df")
    instance(doc, "in", "Scale", "Inner", view="sc.df")
    connect(doc, "k1", "px", "in.x", view="sc.df")
    connect(doc, "k2", "in.y", "py", view="sc.df")
    assert check(doc) == []


def test_C001_end_that_does_not_exist() -> None:
    doc = clean_program()
    connect(doc, "b1", "nope.y", "s2.x")  # no such element
    connect(doc, "b2", "c1", "s1.zz")  # no such port
    connect(doc, "b3", "c1", "p1.p.z")  # no such field
    connect(doc, "b4", "c1", "s1")  # an instance end must name a port
    ds = [d for d in check(doc) if d.code == "C001"]
    assert [(d.ref.view, d.ref.element) for d in ds] == [
        ("df", "b1"),
        ("df", "b2"),
        ("df", "b3"),
        ("df", "b4"),
    ]
    assert related_elements(ds[1]) == {"s1"}


def test_C001_not_repeated_for_an_unknown_function() -> None:
    doc = clean_program()
    instance(doc, "u1", "Nope")  # R002, reported with the declarations
    connect(doc, "b1", "c1", "u1.x")
    assert not [d for d in check(doc) if d.code == "C001"]


def test_C002_no_function_or_interface_port_at_either_end() -> None:
    doc = clean_program()
    connect(doc, "b1", "c1", "v1")
    connect(doc, "b2", "ax.x", "v2")
    ds = [d for d in check(doc) if d.code == "C002"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("b1", {"c1", "v1"}),
        ("b2", {"ax", "v2"}),
    ]


def test_C003_source_that_cannot_be_read() -> None:
    doc = clean_program()
    connect(doc, "b1", "h1.x", "s2.x")  # a function input
    connect(doc, "b2", "ax.pos", "st.x")  # a device's `in` field
    ds = [d for d in check(doc) if d.code == "C003"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("b1", {"h1"}),
        ("b2", {"ax"}),
    ]


def test_C003_C004_interface_ports_seen_from_inside() -> None:
    doc = program()
    doc.functions[0].implementation = composite("sc")
    port_node(doc, "px", "x", view="sc.df")
    port_node(doc, "py", "y", view="sc.df")
    instance(doc, "in", "Scale", "Inner", view="sc.df")
    connect(doc, "k1", "px", "in.x", view="sc.df")
    connect(doc, "b1", "py", "px", view="sc.df")  # the output is read, the input written
    ds = check(doc)
    assert one(ds, "C003").ref.element == "b1"
    assert one(ds, "C004").ref.element == "b1"
    assert one(ds, "C003").ref.view == "sc.df"


def test_C004_sink_that_cannot_be_written() -> None:
    doc = clean_program()
    connect(doc, "b1", "s1.y", "c2")  # a constant
    connect(doc, "b2", "s2.y", "h1.state")  # a function output
    connect(doc, "b3", "st.y", "ax.x")  # a device's `out` field
    ds = [d for d in check(doc) if d.code == "C004"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("b1", {"c2"}),
        ("b2", {"h1"}),
        ("b3", {"ax"}),
    ]


def test_C005_types_do_not_match() -> None:
    doc = clean_program()
    instance(doc, "p2", "Pair")
    connect(doc, "b1", "p1.q", "s2.x", "p2.p")  # Pt into REAL: wrong; Pt into Pt: fine
    constant(doc, "ci", "INTEGER", 1)
    connect(doc, "b2", "ci", "h1.x")  # no implicit INTEGER -> REAL
    ds = [d for d in check(doc) if d.code == "C005"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("b1", {"p1", "s2"}),
        ("b2", {"ci", "h1"}),
    ]


def test_C006_discrete_joined_to_continuous() -> None:
    doc = clean_program()
    instance(doc, "s3", "Scale", "S3")
    connect(doc, "b1", "st.y", "s3.x")
    d = one(check(doc), "C006")
    assert (d.ref.element, related_elements(d)) == ("b1", {"st", "s3"})


def test_C007_input_with_two_sources() -> None:
    doc = clean_program()
    connect(doc, "b1", "c2", "s1.x")
    d = one(check(doc), "C007")
    assert (d.ref.element, d.ref.port) == ("s1", "x")
    assert related_elements(d) == {"k1", "b1"}


def test_C007_overlapping_field_coverage_counts_as_two_sources() -> None:
    doc = clean_program()
    instance(doc, "p2", "Pair")
    connect(doc, "b1", "p1.q", "p2.p")
    connect(doc, "b2", "c1", "p2.p.x")
    d = one(check(doc), "C007")
    assert (d.ref.element, d.ref.port, related_elements(d)) == ("p2", "p", {"b1", "b2"})


def test_C007_output_port_of_the_part_with_two_sources() -> None:
    doc = program()
    doc.functions[0].implementation = composite("sc")
    port_node(doc, "px", "x", view="sc.df")
    port_node(doc, "py", "y", view="sc.df")
    port_node(doc, "py2", "y", view="sc.df")  # the same port drawn twice
    instance(doc, "a", "Scale", "A", view="sc.df")
    instance(doc, "b", "Scale", "B", view="sc.df")
    connect(doc, "k1", "px", "a.x", "b.x", view="sc.df")
    connect(doc, "k2", "a.y", "py", view="sc.df")
    connect(doc, "k3", "b.y", "py2", view="sc.df")
    d = one(check(doc), "C007")
    assert (d.ref.view, d.ref.element, d.ref.port) == ("sc.df", "py", "y")
    assert related_elements(d) == {"k2", "k3"}


def test_C008_structured_sink_with_a_gap() -> None:
    doc = clean_program()
    instance(doc, "p2", "Pair")
    connect(doc, "b1", "c1", "p2.p.x")  # nothing writes p2.p.y
    variable(doc, "vp", "Pt", "where")
    connect(doc, "b2", "s2.y", "vp.y")  # nothing from S2 writes where.x
    ds = [d for d in check(doc) if d.code == "C008"]
    assert [(d.ref.element, d.ref.port, related_elements(d)) for d in ds] == [
        ("p2", "p", {"b1"}),
        ("vp", None, {"b2"}),
    ]


def test_C009_structured_sink_covered_twice_by_one_writer() -> None:
    doc = clean_program()
    variable(doc, "vp", "Pt", "where")
    connect(doc, "b1", "p1.q", "vp")
    connect(doc, "b2", "p1.q.x", "vp.x")
    d = one(check(doc), "C009")
    assert (d.ref.element, related_elements(d)) == ("vp", {"b1", "b2"})


def test_several_writers_of_a_variable_are_fine() -> None:
    doc = clean_program()
    connect(doc, "b1", "s2.y", "v1")  # S1 and S2 both write y (at different times)
    assert check(doc) == []


def test_C010_unconnected_discrete_input() -> None:
    doc = clean_program()
    instance(doc, "s3", "Scale", "S3")
    instance(doc, "st2", "Stream")  # a continuous input may stay unconnected
    d = one(check(doc), "C010")
    assert (d.ref.view, d.ref.element, d.ref.port) == ("df", "s3", "x")


def test_C011_unconnected_bidirectional_output_is_a_warning() -> None:
    doc = clean_program()
    instance(doc, "h2", "Hold")
    connect(doc, "b1", "c2", "h2.x")
    d = one(check(doc), "C011")
    assert (d.ref.element, d.ref.port, d.severity) == ("h2", "state", "warning")
