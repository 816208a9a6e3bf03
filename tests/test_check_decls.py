"""R, T, D, N: references, types, declarations and names (blocks/_check/_decls.py)."""

from __future__ import annotations

from checkerlib import (
    attribute,
    codes,
    composite,
    connect,
    constant,
    device,
    field,
    instance,
    library,
    one,
    port,
    port_node,
    primitive,
    program,
    related_elements,
    run,
    variable,
)

from blocks import Diagnostic
from blocks._check import _decls
from blocks.model import (
    AliasTypeDecl,
    ArrayTypeDecl,
    Body,
    ControlFlowView,
    DataFlowView,
    DeviceTypeDecl,
    Document,
    EnumTypeDecl,
    FunctionDecl,
    Import,
    RecordField,
    RecordTypeDecl,
    SubrangeTypeDecl,
)


def check(doc: Document, *libs: Document) -> list[Diagnostic]:
    return run(_decls, doc, *libs)


def test_the_base_program_is_clean() -> None:
    assert check(program()) == []


def test_a_small_correct_program_is_clean() -> None:
    lib = library("geo")
    doc = program()
    doc.imports.append(Import(library="geo"))
    doc.types.append(EnumTypeDecl(id="t.Mode", name="Mode", values=["idle", "run"]))
    doc.types.append(
        SubrangeTypeDecl(id="t.Pct", name="Pct", base="INTEGER", low=0, high=100, default=5)
    )
    doc.types.append(ArrayTypeDecl(id="t.V3", name="V3", length=3, element="REAL"))
    doc.types.append(AliasTypeDecl(id="t.One", name="One", base="REAL", default=1.0))
    doc.attributes.append(attribute("a.gain", "gain", "REAL", "2.0"))
    instance(doc, "s1", "Scale", "S")
    instance(doc, "g1", "geo.Pair", "G")
    device(doc, "ax", "Axis", "xAxis")
    variable(doc, "v1", "V3", "speeds", initial=[1, 2, 3.5])
    variable(doc, "v2", "geo.Pt", "where")
    constant(doc, "c1", "Pct", 50)
    connect(doc, "k1", "c1", "s1.x")
    assert check(doc, lib) == []


# ---- R ------------------------------------------------------------------------------


def test_R001_missing_import() -> None:
    doc = program()
    doc.imports.append(Import(library="nowhere", version="2"))
    d = one(check(doc), "R001")
    assert d.ref.element == "doc"


def test_R002_unknown_function() -> None:
    doc = program()
    instance(doc, "i1", "Nope")
    instance(doc, "i2", "geo.Pair")  # library not imported
    instance(doc, "i3", "Axis")  # a device type, not a function
    ds = [d for d in check(doc) if d.code == "R002"]
    assert [(d.ref.view, d.ref.element) for d in ds] == [("df", "i1"), ("df", "i2"), ("df", "i3")]


def test_R003_unknown_device_type() -> None:
    doc = program()
    device(doc, "d1", "Nope", "dev")
    d = one(check(doc), "R003")
    assert (d.ref.view, d.ref.element) == ("df", "d1")


def test_R004_port_node_naming_no_interface_port() -> None:
    doc = program()
    doc.functions[0].implementation = composite("sc")
    port_node(doc, "p1", "x", view="sc.df")  # Scale has an input x: fine
    port_node(doc, "p2", "nope", view="sc.df")
    port_node(doc, "p3", "x", view="df")  # a program has no interface
    ds = [d for d in check(doc) if d.code == "R004"]
    assert [(d.ref.view, d.ref.element) for d in ds] == [("df", "p3"), ("sc.df", "p2")]


# ---- T ------------------------------------------------------------------------------


def test_T001_unknown_type_names_everywhere() -> None:
    doc = program()
    doc.attributes.append(attribute("a1", "gain", "Gain"))
    doc.functions[0].inputs[0].type = "ARRAY OF Angle"
    doc.device_types[0].fields[0].type = "real"
    doc.types.append(ArrayTypeDecl(id="t.A", name="A", length=2, element="Nope"))
    variable(doc, "v1", "geo.Pt", "p")
    constant(doc, "c1", "Foo", 1)
    ds = [d for d in check(doc) if d.code == "T001"]
    assert {d.ref.element for d in ds} == {"a1", "f.Scale.x", "d.Axis.pos", "t.A", "v1", "c1"}
    assert next(d for d in ds if d.ref.element == "v1").ref.view == "df"


def test_T002_malformed_type_expression() -> None:
    doc = program()
    variable(doc, "v1", "ARRAY x OF REAL", "v")
    d = one(check(doc), "T002")
    assert (d.ref.view, d.ref.element) == ("df", "v1")
    assert d.ref.span is not None


def test_T003_type_defined_in_terms_of_itself() -> None:
    doc = program()
    doc.types.append(RecordTypeDecl(id="t.A", name="A", fields=[RecordField(name="b", type="B")]))
    doc.types.append(ArrayTypeDecl(id="t.B", name="B", length=2, element="A"))
    doc.types.append(RecordTypeDecl(id="t.C", name="C", fields=[RecordField(name="c", type="C")]))
    ds = [d for d in check(doc) if d.code == "T003"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("t.A", {"t.B"}),
        ("t.C", set()),
    ]


# ---- D ------------------------------------------------------------------------------


def test_D001_enumeration_without_values() -> None:
    doc = program()
    doc.types.append(EnumTypeDecl(id="t.E", name="E", values=[]))
    assert one(check(doc), "D001").ref.element == "t.E"


def test_D002_duplicate_enumeration_value() -> None:
    doc = program()
    doc.types.append(EnumTypeDecl(id="t.E", name="E", values=["a", "b", "a"]))
    assert one(check(doc), "D002").ref.element == "t.E"


def test_D003_empty_subrange() -> None:
    doc = program()
    doc.types.append(SubrangeTypeDecl(id="t.S", name="S", base="INTEGER", low=5, high=1))
    doc.types.append(EnumTypeDecl(id="t.E", name="E", values=["a", "b", "c"]))
    doc.types.append(SubrangeTypeDecl(id="t.T", name="T", base="E", low="c", high="b"))
    ds = [d for d in check(doc) if d.code == "D003"]
    assert [d.ref.element for d in ds] == ["t.S", "t.T"]


def test_D004_subrange_of_a_non_scalar_base() -> None:
    doc = program()
    doc.types.append(SubrangeTypeDecl(id="t.S", name="S", base="BOOLEAN", low=False, high=True))
    doc.types.append(SubrangeTypeDecl(id="t.T", name="T", base="Pt", low=0, high=1))
    ds = [d for d in check(doc) if d.code == "D004"]
    assert [d.ref.element for d in ds] == ["t.S", "t.T"]


def test_D005_subrange_bound_not_a_value_of_its_base() -> None:
    doc = program()
    doc.types.append(SubrangeTypeDecl(id="t.S", name="S", base="INTEGER", low=0.5, high=3))
    assert one(check(doc), "D005").ref.element == "t.S"


def test_D006_defaults_that_do_not_fit() -> None:
    doc = program()
    doc.types += [
        EnumTypeDecl(id="t.E", name="E", values=["a", "b"], default="c"),
        SubrangeTypeDecl(id="t.S", name="S", base="INTEGER", low=0, high=9, default=10),
        RecordTypeDecl(
            id="t.R", name="R", fields=[RecordField(name="x", type="INTEGER", default=0.5)]
        ),
        ArrayTypeDecl(id="t.A", name="A", length=2, element="REAL", default=[1.0]),
        AliasTypeDecl(id="t.L", name="L", base="BOOLEAN", default=0),
    ]
    ds = [d for d in check(doc) if d.code == "D006"]
    assert [d.ref.element for d in ds] == ["t.E", "t.S", "t.R", "t.A", "t.L"]


def test_D007_duplicate_record_field() -> None:
    doc = program()
    doc.types.append(
        RecordTypeDecl(
            id="t.R",
            name="R",
            fields=[RecordField(name="x", type="REAL"), RecordField(name="x", type="REAL")],
        )
    )
    assert one(check(doc), "D007").ref.element == "t.R"


def test_D008_open_array_outside_a_function_interface() -> None:
    doc = program()
    doc.attributes.append(attribute("a1", "gains", "ARRAY OF REAL"))
    doc.device_types[0].fields[0].type = "ARRAY OF REAL"
    doc.types.append(AliasTypeDecl(id="t.L", name="L", base="ARRAY OF REAL", default=[]))
    doc.functions[0].inputs[0].type = "ARRAY 3 OF ARRAY OF REAL"  # only outermost may be open
    variable(doc, "v1", "ARRAY OF REAL", "v")
    ds = [d for d in check(doc) if d.code == "D008"]
    assert {d.ref.element for d in ds} == {"a1", "d.Axis.pos", "t.L", "f.Scale.x", "v1"}
    # Move's open-array ports are fine: no diagnostic for f.Move.*
    assert not any(d.ref.element and d.ref.element.startswith("f.Move") for d in ds)


def test_open_array_variables_inside_a_function_with_open_ports_are_fine() -> None:
    doc = program()
    doc.functions[4].implementation = composite("mv")  # Move
    variable(doc, "v1", "ARRAY OF REAL", "origin", view="mv.df")
    doc.functions[0].implementation = composite("sc")  # Scale: no open port
    variable(doc, "v2", "ARRAY OF REAL", "origin", view="sc.df")
    d = one(check(doc), "D008")
    assert (d.ref.view, d.ref.element) == ("sc.df", "v2")


def test_D009_function_declaring_error() -> None:
    doc = program()
    doc.functions[0].events = ["done", "error"]
    assert one(check(doc), "D009").ref.element == "f.Scale"


def test_D010_function_without_events() -> None:
    doc = program()
    doc.functions[0].events = []
    assert one(check(doc), "D010").ref.element == "f.Scale"


def test_D011_bidirectional_input() -> None:
    doc = program()
    doc.functions[0].inputs[0].bidirectional = True
    assert one(check(doc), "D011").ref.element == "f.Scale.x"


def test_D012_constant_value_does_not_fit() -> None:
    doc = program()
    constant(doc, "c1", "INTEGER", 1.5)
    d = one(check(doc), "D012")
    assert (d.ref.view, d.ref.element) == ("df", "c1")


def test_D013_initial_value_does_not_fit() -> None:
    doc = program()
    variable(doc, "v1", "Pt", "p", initial={"x": 1.0})
    d = one(check(doc), "D013")
    assert (d.ref.view, d.ref.element) == ("df", "v1")


def test_D014_declaration_without_implementation_is_a_warning_in_a_program() -> None:
    doc = program()
    doc.functions[0].implementation = None
    doc.device_types[0].implementation = None
    ds = [d for d in check(doc) if d.code == "D014"]
    assert [(d.ref.element, d.severity) for d in ds] == [
        ("f.Scale", "warning"),
        ("d.Axis", "warning"),
    ]
    lib = library("lib")
    lib.functions[0].implementation = None
    assert "D014" not in codes(check(lib))


def test_D015_program_without_body() -> None:
    doc = program(body=False)
    assert one(check(doc), "D015").ref.element == "doc"


def test_D016_library_with_body() -> None:
    lib = library("lib")
    lib.body = Body(dataflow=DataFlowView(id="df"), controlflow=ControlFlowView(id="cf"))
    assert one(check(lib), "D016").ref.element == "doc"


def test_D017_type_too_large() -> None:
    doc = program()
    doc.types.append(ArrayTypeDecl(id="t.Big", name="Big", length=1_000_000, element="Pt"))
    assert one(check(doc), "D017").ref.element == "t.Big"


# ---- N ------------------------------------------------------------------------------


def test_N001_duplicate_type_name() -> None:
    doc = program()
    doc.types.append(EnumTypeDecl(id="t.Pt2", name="Pt", values=["a"]))
    doc.types.append(EnumTypeDecl(id="t.R", name="REAL", values=["a"]))
    ds = [d for d in check(doc) if d.code == "N001"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("t.Pt2", {"t.Pt"}),
        ("t.R", set()),
    ]


def test_N002_duplicate_function_name() -> None:
    doc = program()
    doc.functions.append(FunctionDecl(id="f.Scale2", name="Scale", implementation=primitive()))
    d = one(check(doc), "N002")
    assert (d.ref.element, related_elements(d)) == ("f.Scale2", {"f.Scale"})


def test_N003_duplicate_device_type_name() -> None:
    doc = program()
    doc.device_types.append(DeviceTypeDecl(id="d.Axis2", name="Axis", implementation=primitive()))
    d = one(check(doc), "N003")
    assert (d.ref.element, related_elements(d)) == ("d.Axis2", {"d.Axis"})


def test_N004_duplicate_attribute_at_one_level() -> None:
    doc = program()
    doc.attributes += [attribute("a1", "gain", value="1.0"), attribute("a2", "gain", value="2.0")]
    doc.functions[0].attributes.append(attribute("f.Scale.k2", "k", value="2.0"))
    # the same name at two levels (document, function) is shadowing, not a duplicate
    doc.functions[1].attributes.append(attribute("f.Pair.gain", "gain", value="3.0"))
    ds = [d for d in check(doc) if d.code == "N004"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("a2", {"a1"}),
        ("f.Scale.k2", {"f.Scale.k"}),
    ]


def test_N005_duplicate_port_name() -> None:
    doc = program()
    doc.functions[0].outputs.append(port("f.Scale.x2", "x"))
    d = one(check(doc), "N005")
    assert (d.ref.element, related_elements(d)) == ("f.Scale.x2", {"f.Scale.x"})


def test_N006_duplicate_event_name() -> None:
    doc = program()
    doc.functions[0].events = ["done", "done"]
    assert one(check(doc), "N006").ref.element == "f.Scale"


def test_N007_duplicate_field_name() -> None:
    doc = program()
    doc.device_types[0].fields.append(field("d.Axis.x2", "x", direction="out"))
    d = one(check(doc), "N007")
    assert (d.ref.element, related_elements(d)) == ("d.Axis.x2", {"d.Axis.x"})


def test_N008_duplicate_name_in_a_view() -> None:
    doc = program()
    instance(doc, "i1", "Scale", "S")
    device(doc, "d1", "Axis", "S")
    variable(doc, "v1", "REAL", "S")
    variable(doc, "v2", "REAL")  # unnamed variables have no name to clash
    variable(doc, "v3", "REAL")
    ds = [d for d in check(doc) if d.code == "N008"]
    assert [(d.ref.view, d.ref.element, related_elements(d)) for d in ds] == [
        ("df", "d1", {"i1"}),
        ("df", "v1", {"i1"}),
    ]


def test_N009_name_used_for_data_and_for_an_attribute() -> None:
    doc = program()
    doc.attributes.append(attribute("a.speed", "speed", value="1.0"))
    variable(doc, "v1", "REAL", "speed")
    device(doc, "d1", "Axis", "tick")  # the built-in attribute
    ds = [d for d in check(doc) if d.code == "N009"]
    assert [(d.ref.element, related_elements(d)) for d in ds] == [
        ("v1", {"a.speed"}),
        ("d1", set()),
    ]


def test_N009_interface_port_named_like_an_attribute() -> None:
    doc = program()
    doc.functions[0].implementation = composite("sc")
    doc.functions[0].inputs[0].name = "k"  # Scale's own attribute is k
    d = one(check(doc), "N009")
    assert (d.ref.element, related_elements(d)) == ("f.Scale.x", {"f.Scale.k"})


def test_N010_duplicate_element_id() -> None:
    doc = program()
    doc.attributes.append(attribute("x1", "gain", value="1.0"))
    constant(doc, "x1", "REAL", 0.0)
    connect(doc, "x1", "x1", "v9")  # a third use: still one diagnostic
    d = one(check(doc), "N010")
    assert (d.ref.element, d.related) == ("x1", ())


def test_N011_invalid_name() -> None:
    doc = program()
    doc.types.append(EnumTypeDecl(id="t.E", name="E", values=["ok", "not ok"]))
    doc.attributes.append(attribute("a1", "AND", value="1.0"))
    variable(doc, "v1", "REAL", "my var")
    ds = [d for d in check(doc) if d.code == "N011"]
    assert [d.ref.element for d in ds] == ["t.E", "a1", "v1"]


def test_N011_instance_and_program_names_follow_the_same_rule() -> None:
    """An instance and the program are named like everything else: the generated code
    takes identifiers from them (docs/codegen.md §6)."""
    doc = program("my program")
    instance(doc, "i1", "Scale", "S 1")
    instance(doc, "i2", "Scale", "OR")
    instance(doc, "i3", "Scale", "k")  # a valid name, whatever the generated code calls k
    ds = [d for d in check(doc) if d.code == "N011"]
    assert [d.ref.element for d in ds] == ["doc", "i1", "i2"]
    assert "the program 'my program' is not a valid name" in ds[0].message
    assert "the instance 'S 1' is not a valid name" in ds[1].message
    assert [d.ref.view for d in ds] == [None, "df", "df"]
    lib = library("no-lib")
    assert [d.ref.element for d in check(lib) if d.code == "N011"] == ["doc"]


def test_library_is_checked_on_its_own() -> None:
    lib = library("lib")
    lib.functions[0].events = []
    doc = program()
    doc.imports.append(Import(library="lib"))
    assert check(doc, lib) == []
    assert one(check(lib), "D010").ref.element == "lib:f.Scale"
