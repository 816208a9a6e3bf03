"""A: attributes (blocks/_check/_attributes.py)."""

from __future__ import annotations

from checkerlib import (
    attribute,
    composite,
    connect,
    constant,
    dataflow,
    device,
    instance,
    library,
    one,
    program,
    related_elements,
    run,
    variable,
)

from blocks import Diagnostic
from blocks._check import _attributes
from blocks.model import DeviceNode, Document, Import, InstanceNode


def check(doc: Document, *libs: Document) -> list[Diagnostic]:
    return run(_attributes, doc, *libs)


def settings(doc: Document, node_id: str) -> dict[str, str]:
    """The attribute settings of an instance or device of the program's view."""
    node = next(n for n in dataflow(doc).nodes if n.id == node_id)
    assert isinstance(node, InstanceNode | DeviceNode)
    return node.attributes


def clean_program() -> Document:
    doc = program()
    doc.attributes += [
        attribute("a.tick", "tick", "REAL", "0.002"),
        attribute("a.gain", "gain", "REAL", "2.0"),
        attribute("a.speed", "speed", "REAL", "gain * 3.0 + FLOAT(2)"),
        attribute("a.chan", "chan", "INTEGER", "1", mode="local"),
        attribute("a.later", "later", "REAL"),  # global: a run configuration sets it
    ]
    instance(doc, "s1", "Scale", "S1", attributes={"k": "gain / tick"})
    instance(doc, "s2", "Scale", "S2")  # k keeps its default
    device(doc, "ax", "Axis", "xAxis", attributes={"channel": "chan + 1"})
    constant(doc, "c1", "REAL", 1.0)
    connect(doc, "k1", "c1", "s1.x", "s2.x")
    return doc


def test_a_small_correct_program_is_clean() -> None:
    assert check(clean_program()) == []


def test_a_composite_part_sees_its_own_attributes() -> None:
    doc = clean_program()
    doc.functions[0].implementation = composite("sc")
    doc.functions[0].attributes.append(attribute("f.Scale.k2", "k2", "REAL", "k * speed"))
    instance(doc, "in", "Scale", "Inner", view="sc.df", attributes={"k": "k2 + gain"})
    assert check(doc) == []


def test_redeclaring_a_library_local_attribute_name_is_fine() -> None:
    lib = library("lib")
    lib.attributes.append(attribute("lib:a.limit", "limit", "REAL", "1.0", mode="local"))
    doc = clean_program()
    doc.imports.append(Import(library="lib"))
    doc.attributes.append(attribute("a.limit", "limit", "REAL", "5.0"))
    instance(doc, "ls", "lib.Scale", "LS", attributes={"k": "limit"})
    connect(doc, "k9", "c1", "ls.x")
    assert check(doc, lib) == []


def test_A001_value_that_does_not_parse() -> None:
    doc = clean_program()
    doc.attributes.append(attribute("a.bad", "bad", "REAL", "1.0 +"))
    settings(doc, "s1")["k"] = "2.0 * (gain"
    ds = [d for d in check(doc) if d.code == "A001"]
    assert [(d.ref.view, d.ref.element, d.ref.port) for d in ds] == [
        (None, "a.bad", None),
        ("df", "s1", "k"),
    ]
    assert all(d.ref.span is not None for d in ds)


def test_A002_value_that_does_not_type_check() -> None:
    doc = clean_program()
    doc.attributes.append(attribute("a.bad", "bad", "REAL", "1"))  # INTEGER for a REAL
    doc.attributes.append(attribute("a.who", "who", "REAL", "nobody * 2.0"))
    settings(doc, "s1")["k"] = "TRUE"
    ds = [d for d in check(doc) if d.code == "A002"]
    assert [(d.ref.element, d.ref.port) for d in ds] == [
        ("a.bad", None),
        ("a.who", None),
        ("s1", "k"),
    ]


def test_A003_value_that_is_not_constant() -> None:
    doc = clean_program()
    doc.attributes.append(attribute("a.t0", "t0", "REAL", "NOW()"))
    variable(doc, "v1", "REAL", "level")
    settings(doc, "s1")["k"] = "level * 2.0"
    ds = [d for d in check(doc) if d.code == "A003"]
    assert [(d.ref.element, d.ref.port) for d in ds] == [("a.t0", None), ("s1", "k")]


def test_A004_attributes_defined_in_terms_of_each_other() -> None:
    doc = clean_program()
    doc.attributes += [
        attribute("a.p", "p", "REAL", "q + 1.0"),
        attribute("a.q", "q", "REAL", "p * 2.0"),
        attribute("a.r", "r", "REAL", "r"),
    ]
    ds = [d for d in check(doc) if d.code == "A004"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("a.p", {"a.q"}),
        ("a.r", set()),
    ]


def test_A005_setting_an_attribute_that_is_not_declared() -> None:
    doc = clean_program()
    settings(doc, "s1")["gain"] = "1.0"
    d = one(check(doc), "A005")
    assert (d.ref.view, d.ref.element, d.ref.port) == ("df", "s1", "gain")


def test_A006_setting_a_local_attribute_from_outside() -> None:
    doc = clean_program()
    doc.functions[0].attributes[0].mode = "local"
    d = one(check(doc), "A006")
    assert (d.ref.element, d.ref.port) == ("s1", "k")


def test_A007_attribute_without_value_where_it_is_used() -> None:
    doc = clean_program()
    device(doc, "ay", "Axis", "yAxis", attributes={})  # channel has no default
    doc.attributes.append(attribute("a.loc", "loc", "REAL", mode="local"))
    ds = [d for d in check(doc) if d.code == "A007"]
    assert [(d.ref.element, d.ref.port) for d in ds] == [("a.loc", None), ("ay", "channel")]


def test_A008_tick_must_be_a_real_with_a_known_value() -> None:
    for typ, value in (("INTEGER", "1"), ("REAL", None), ("REAL", "later")):
        doc = clean_program()
        doc.attributes[0] = attribute("a.tick", "tick", typ, value)
        d = one(check(doc), "A008")
        assert d.ref.element == "a.tick", (typ, value)


def test_a_negative_tick_is_left_to_the_timing_rules() -> None:
    doc = clean_program()
    doc.attributes[0] = attribute("a.tick", "tick", "REAL", "-0.001")
    assert "A008" not in [d.code for d in check(doc)]
