"""The FMU's variables, drawn from the sequential IR (docs/fmu.md): inputs from the HAL
bindings, outputs the actuator commands and the program's state, parameters given by
the caller (the program's attributes, folded into the code); and the texts written
from them: `modelDescription.xml` (FMI 2.0 or 3.0), `buildDescription.xml` (FMI 3.0)
and the C table `df_fmu_model.c` / `df_fmu_model.h`.

No user text reaches XML unescaped (`_x`: XML-escaped, control characters dropped) or
C (`c_string`, `comment`).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from typing import Literal

from ...._common import CodegenError
from ....ir.map import MappedProgram
from .._emit import c_real, c_string, comment, slot_type

VarType = Literal["Real", "Integer", "Boolean", "String"]


@dataclass(frozen=True)
class FmuParameter:
    """A parameter of the FMU: an attribute of the program (`xAxis.Kp`), its compiled
    value, unit and description. Settable before initialisation when the tunable lowering
    gave it a "param" slot (`SeqProgram.params`); else folded into the code (fixed)."""

    name: str
    type: Literal["Real", "Integer"]
    value: float
    unit: str = ""
    description: str = ""


TUNABLE_NOTE = "settable before initialisation"
FIXED_NOTE = (
    "fixed at generation (a period, an expression or another attribute uses it): "
    "build the FMU again with --attr to change it"
)


def _param_index(mapped: MappedProgram, name: str, vtype: str) -> int:
    """The index of a tunable parameter's slot in its typed array of the instance's
    state (df_storage: `r` for Real, `i` for Integer), or -1: folded."""
    seq = mapped.seq
    slot = seq.params.get(name)
    if slot is None:
        return -1
    ty_ = slot_type(seq.slots[slot])
    if ty_ != ("d" if vtype == "Real" else "i"):
        return -1
    return sum(1 for s in seq.slots[:slot] if slot_type(s) == ty_)


@dataclass(frozen=True)
class FmuVar:
    name: str
    type: VarType
    role: str  # DFM_* of df_fmu.h without the prefix
    causality: str  # input, output, parameter, independent
    channel: int = 0
    start: float | None = None
    unit: str = ""
    description: str = ""


# descriptions of the HAL's readings and commands (docs/codegen_c.md, "The runtime and
# the HAL"; docs/machine.md)
_DESCRIBE = {
    "POS": "position read by the sensor {dev} (channel {ch}), in m",
    "POS_STATUS": "status of the sensor {dev}: 0 fine, 1 sensor_dead, 2 sensor_stuck",
    "ACT_STATUS": (
        "status of the drive {dev}: 0 fine, 3 actuator_dead, 4 actuator_saturated, 5 end_stop"
    ),
    "TOUCH_LEFT": "left touch sensor of {dev} (channel {ch}): the finger at the lower x",
    "TOUCH_RIGHT": "right touch sensor of {dev} (channel {ch})",
    "COMMAND": "command of the actuator {dev} (channel {ch}), in N; 0 in the safe state",
}

# The FMU's HAL holds one entry per channel up to the highest the program binds
# (DFM_NCHANNELS in df_fmu_model.h); a channel beyond this bound is refused.
MAX_CHANNEL = 65_535


def _rel(path: str, root: str) -> str:
    rest = path[len(root) + 1 :] if path.startswith(root + "/") else path
    return rest.replace("/", ".")


def variables(mapped: MappedProgram, parameters: list[FmuParameter]) -> list[FmuVar]:
    """Every variable, in value-reference order (the value reference is the index)."""
    seq = mapped.seq
    root = seq.name
    out: list[FmuVar] = []
    seen_status: set[tuple[str, str]] = set()
    for h in seq.hal:
        if not 0 <= h.channel <= MAX_CHANNEL:
            raise CodegenError(f"{h.device}: channel {h.channel} outside 0..{MAX_CHANNEL}")
        dev = _rel(h.device, root)
        fmt = {"dev": h.device, "ch": h.channel}
        if h.symbol == "std.PositionSensor":
            kinds = [("POS", "Real", f"{dev}.{h.field}", "m", 0.0)]
            kinds.append(("POS_STATUS", "Integer", f"{dev}.status", "", 0.0))
        elif h.symbol == "std.Actuator":
            kinds = [("COMMAND", "Real", f"{dev}.{h.field}", "N", None)]
            kinds.append(("ACT_STATUS", "Integer", f"{dev}.status", "", 0.0))
        elif h.symbol == "std.LRSensor":
            role = "TOUCH_RIGHT" if h.field == "right" else "TOUCH_LEFT"
            kinds = [(role, "Boolean", f"{dev}.{h.field}", "", 0.0)]
        else:
            raise CodegenError(f"{h.device}: no FMU variable for a {h.symbol} binding")
        for role, vtype, name, unit, start in kinds:
            if role.endswith("STATUS"):
                if (role, dev) in seen_status:
                    continue
                seen_status.add((role, dev))
            out.append(
                FmuVar(
                    name,
                    vtype,  # type: ignore[arg-type]
                    role,
                    "output" if role == "COMMAND" else "input",
                    h.channel,
                    start,
                    unit,
                    _DESCRIBE[role].format(**fmt),
                )
            )
    out += [
        FmuVar(
            "event",
            "Integer",
            "EVENT",
            "output",
            description=("the program's terminal event: 0 running, 1 done, 2 error (safe state)"),
        ),
        FmuVar(
            "error",
            "Integer",
            "ERROR",
            "output",
            description=(
                "0, or 1 + the error site of the program's first error (docs/codegen.md §4.2)"
            ),
        ),
        FmuVar(
            "errorCode",
            "String",
            "ERROR_CODE",
            "output",
            description=(
                "the code of that error: sensor_dead, missed, overflow, ... (empty: none)"
            ),
        ),
        FmuVar(
            "errorElement",
            "String",
            "ERROR_ELEMENT",
            "output",
            description=("the diagram element that raised it (PickAndPlace/xAxis/sensor)"),
        ),
        FmuVar("ticks", "Integer", "TICKS", "output", description="ticks run since the start"),
    ]
    names = {v.name for v in out}
    for p in parameters:
        if p.name in names:
            raise CodegenError(f"the FMU parameter {p.name!r} has the name of a variable")
        names.add(p.name)
        index = _param_index(mapped, p.name, p.type)
        note = TUNABLE_NOTE if index >= 0 else FIXED_NOTE
        text = f"{p.description}; {note}" if p.description else note
        out.append(FmuVar(p.name, p.type, "PARAM", "parameter", index, p.value, p.unit, text))
    return out


# ----------------------------------------------------------------------------- XML


_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\ud800-\udfff\ufffe\uffff]")


def _x(text: str) -> str:
    """Text for an XML attribute value: escaped, without what XML 1.0 cannot hold."""
    text = _CONTROL.sub("", text)
    return (
        text.replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
        .replace("\n", "&#10;")
        .replace("\r", "&#13;")
        .replace("\t", "&#9;")
    )


def model_identifier(name: str) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "Program"
    return ident if not ident[0].isdigit() else "P_" + ident


_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*\Z")

# units: name -> SI base exponents (FMI BaseUnit attributes)
_BASE = {
    "m": {"m": 1},
    "s": {"s": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N/(m s)": {"kg": 1, "s": -3},
    "N/(m.s)": {"kg": 1, "s": -3},
}


def _units(vs: list[FmuVar]) -> list[str]:
    used = sorted({v.unit for v in vs if v.unit and v.type == "Real"})
    if not used:
        return []
    out = ["  <UnitDefinitions>"]
    for u in used:
        base = _BASE.get(u)
        if base:
            attrs = " ".join(f'{k}="{e}"' for k, e in base.items())
            out.append(f'    <Unit name="{_x(u)}"><BaseUnit {attrs}/></Unit>')
        else:
            out.append(f'    <Unit name="{_x(u)}"/>')
    out.append("  </UnitDefinitions>")
    return out


def _num(v: float, vtype: str) -> str:
    if vtype == "Integer":
        return str(int(v))
    if vtype == "Boolean":
        return "true" if v else "false"
    return repr(float(v))


def _desc(v: FmuVar) -> str:
    return f' description="{_x(v.description)}"' if v.description else ""


def source_files(fmi: int) -> list[str]:
    wrapper = "df_fmi2.c" if fmi == 2 else "df_fmi3.c"
    return ["program.c", "dualflow_rt.c", "df_fmu.c", "df_fmu_model.c", wrapper]


def guid(mapped: MappedProgram, vs: list[FmuVar], sources: dict[str, str], fmi: int) -> str:
    h = hashlib.sha256(f"fmi{fmi}\0".encode())
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + sources[name].encode() + b"\0")
    for v in vs:
        h.update(repr(v).encode())
    d = h.hexdigest()
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


def _head(mapped: MappedProgram, fmi: int, token: str, vs: list[FmuVar]) -> list[str]:
    seq = mapped.seq
    naming = "structured" if all(_IDENT.match(v.name) for v in vs) else "flat"
    desc = (
        f"The controller {seq.name} generated by Dualflow (C back end, mapping "
        f"{mapped.name}): one tick of {seq.tick!r} s per communication step of the tick"
    )
    key = "guid" if fmi == 2 else "instantiationToken"
    version = "2.0" if fmi == 2 else "3.0"
    return [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="{version}" modelName="{_x(seq.name)}" '
        f'{key}="{token}" description="{_x(desc)}" generationTool="Dualflow" '
        f'variableNamingConvention="{naming}"'
        + (' numberOfEventIndicators="0">' if fmi == 2 else ">"),
    ]


def model_description_2(mapped: MappedProgram, vs: list[FmuVar], token: str) -> str:
    seq = mapped.seq
    ident = model_identifier(seq.name)
    out = _head(mapped, 2, token, vs)
    out.append(
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="false" '
        'canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
        'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false" '
        'canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
        'providesDirectionalDerivative="false">'
    )
    out.append("    <SourceFiles>")
    out += [f'      <File name="{f}"/>' for f in source_files(2)]
    out.append("    </SourceFiles>")
    out.append("  </CoSimulation>")
    out += _units(vs)
    out.append("  <LogCategories>")
    out.append('    <Category name="logStatusWarning" description="the program\'s errors"/>')
    out.append('    <Category name="logStatusError" description="misuse of the FMU"/>')
    out.append("  </LogCategories>")
    out.append(f'  <DefaultExperiment startTime="0.0" stepSize="{seq.tick!r}"/>')
    out.append("  <ModelVariables>")
    for vr, v in enumerate(vs):
        if v.causality == "parameter":
            extra = ' variability="fixed" initial="exact"'
        else:
            extra = ' variability="discrete"'
        out.append(
            f'    <ScalarVariable name="{_x(v.name)}" valueReference="{vr}" '
            f'causality="{v.causality}"{extra}{_desc(v)}>'
        )
        attrs = ""
        if v.start is not None and v.causality != "output":
            attrs += f' start="{_num(v.start, v.type)}"'
        if v.unit and v.type == "Real":
            attrs += f' unit="{_x(v.unit)}"'
        out.append(f"      <{v.type}{attrs}/>")
        out.append("    </ScalarVariable>")
    out.append("  </ModelVariables>")
    outputs = [i + 1 for i, v in enumerate(vs) if v.causality == "output"]
    out.append("  <ModelStructure>")
    out.append("    <Outputs>")
    out += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    out.append("    </Outputs>")
    out.append("    <InitialUnknowns>")
    out += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    out.append("    </InitialUnknowns>")
    out.append("  </ModelStructure>")
    out.append("</fmiModelDescription>")
    return "\n".join(out) + "\n"


_TYPE3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def model_description_3(mapped: MappedProgram, vs: list[FmuVar], token: str) -> str:
    seq = mapped.seq
    ident = model_identifier(seq.name)
    out = _head(mapped, 3, token, vs)
    out.append(
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="false" '
        f'fixedInternalStepSize="{seq.tick!r}" canBeInstantiatedOnlyOncePerProcess="false" '
        'canGetAndSetFMUState="false" canSerializeFMUState="false" '
        'providesDirectionalDerivatives="false" providesAdjointDerivatives="false" '
        'hasEventMode="false" providesIntermediateUpdate="false" '
        'canReturnEarlyAfterIntermediateUpdate="false"/>'
    )
    out += _units(vs)
    out.append("  <LogCategories>")
    out.append('    <Category name="logStatusWarning" description="the program\'s errors"/>')
    out.append('    <Category name="logStatusError" description="misuse of the FMU"/>')
    out.append("  </LogCategories>")
    out.append(f'  <DefaultExperiment startTime="0.0" stepSize="{seq.tick!r}"/>')
    out.append("  <ModelVariables>")
    time_vr = len(vs)
    out.append(
        f'    <Float64 name="time" valueReference="{time_vr}" causality="independent" '
        'variability="continuous" description="simulation time" unit="s"/>'
    )
    for vr, v in enumerate(vs):
        t3 = _TYPE3[v.type]
        attrs = f'name="{_x(v.name)}" valueReference="{vr}" causality="{v.causality}"'
        if v.causality == "parameter":
            attrs += ' variability="fixed" initial="exact"'
        else:
            attrs += ' variability="discrete"'
        attrs += _desc(v)
        if v.unit and v.type == "Real":
            attrs += f' unit="{_x(v.unit)}"'
        if v.start is not None and v.causality != "output" and v.type != "String":
            attrs += f' start="{_num(v.start, v.type)}"'
        out.append(f"    <{t3} {attrs}/>")
    out.append("  </ModelVariables>")
    out.append("  <ModelStructure>")
    outputs = [i for i, v in enumerate(vs) if v.causality == "output"]
    out += [f'    <Output valueReference="{i}" dependencies=""/>' for i in outputs]
    out += [f'    <InitialUnknown valueReference="{i}" dependencies=""/>' for i in outputs]
    out.append("  </ModelStructure>")
    out.append("</fmiModelDescription>")
    return "\n".join(out) + "\n"


def build_description(mapped: MappedProgram, cfun_sources: list[str] | None = None) -> str:
    """FMI 3's buildDescription.xml: the FMU's sources; `cfun_sources`, the wrappers of
    imported C functions, as a set of their own (C99, no warnings, -O2 without FMA
    contraction: codegen/backends/cfun_build.py)."""
    ident = model_identifier(mapped.seq.name)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{ident}">',
        '    <SourceFileSet language="C99">',
    ]
    out += [f'      <SourceFile name="{f}"/>' for f in source_files(3)]
    out += [
        '      <PreprocessorDefinition name="_POSIX_C_SOURCE" value="200809L"/>',
        "    </SourceFileSet>",
    ]
    if cfun_sources:
        out.append(
            '    <SourceFileSet language="C99" compiler="gcc" '
            'compilerOptions="-O2 -ffp-contract=off -fno-common -w">'
        )
        out += [f'      <SourceFile name="{_x(f)}"/>' for f in cfun_sources]
        out.append("    </SourceFileSet>")
    out += [
        '    <Library name="m"/>',
        '    <Library name="pthread"/>',
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
    ]
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- C


def c_model(mapped: MappedProgram, vs: list[FmuVar], token: str, fmi: int) -> dict[str, str]:
    name = mapped.seq.name
    nchannels = max((b.channel for b in mapped.seq.hal), default=0) + 1
    h = [
        f"/* df_fmu_model.h - generated by Dualflow: the FMI {fmi}.0 variables of",
        f" * {comment(name)} (docs/fmu.md). Regenerate with `dualflow fmu`; do not edit. */",
        "#ifndef DF_FMU_MODEL_H",
        "#define DF_FMU_MODEL_H",
        "",
        f"#define DFM_GUID {c_string(token)}",
        f"#define DFM_TIME_VR {len(vs)}u  /* FMI 3: the independent variable time */",
        f"#define DFM_NCHANNELS {nchannels}  /* HAL channels 0 .. the highest the program binds */",
        "",
        "#endif",
        "",
    ]
    c = [
        "/* df_fmu_model.c - generated by Dualflow: which value reference is which input,",
        " * output or parameter (df_fmu.h). Regenerate with `dualflow fmu`; do not edit. */",
        '#include "df_fmu.h"',
        "",
        f"const unsigned DFM_NVARS = {len(vs)}u;",
        "",
        f"const dfm_var DFM_VARS[{len(vs)}] = {{",
    ]
    ctype = {
        "Real": "DFM_T_REAL",
        "Integer": "DFM_T_INT",
        "Boolean": "DFM_T_BOOL",
        "String": "DFM_T_STRING",
    }
    for vr, v in enumerate(vs):
        start = c_real(v.start if v.start is not None else 0.0)
        c.append(
            f"    {{{c_string(v.name)}, {ctype[v.type]}, DFM_{v.role}, {v.channel}, {start}}},"
            f"  /* {vr} */"
        )
    c.append("};")
    c.append("")
    return {"df_fmu_model.h": "\n".join(h), "df_fmu_model.c": "\n".join(c)}
