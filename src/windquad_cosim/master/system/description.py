"""System descriptions: components, connections, start values, master settings
and recording, read from TOML or from an SSP (an .ssp archive or an unpacked
.ssd; master/ssp/read.py reads it into the same dict).

A file may `extends = "other.toml"` (or `"system.ssp"`): the other file is read first and this one
is merged over it (tables merge key by key, `connections` are added to the
base's, anything else replaces; `replace = ["connections", ...]` states those
keys anew instead of merging them; [design] and [campaign] are never inherited), so every
experiment reuses the standard wiring in experiments/systems/windquad.toml and
overrides only what differs. FMU paths are relative to the file that names them;
"@fmus/NAME" is this project's built FMU NAME (for the component's fmi_version)."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import SystemDescriptionError
from ...paths import built_fmu
from .names import endpoint_text, split_connection, split_endpoint
from .schema import SYSTEM, TOP_KEYS, Table, schema_problems
from .transforms import SEPARATOR, Transform, parse_transform

ALGORITHMS = ("jacobi", "gauss-seidel")
EXTRAPOLATIONS = ("zoh", "linear")
KERNELS = ("auto", "native", "python")
ESTIMATES = ("none", "richardson")  # master.error_estimate (master/execution/richardson.py)
STEP_CONTROLS = ("fixed", "adaptive")  # master.step_control (master/execution/adaptive.py)
COUPLINGS = ("explicit", "iterative")  # master.coupling (master/execution/coupling.py)
COUPLING_METHODS = ("fixed-point", "newton")  # master.coupling_method
COUPLING_SCOPES = ("point", "step")  # master.coupling_scope


@dataclass(frozen=True)
class Endpoint:
    component: str
    variable: str
    # "comp.var?": only if the component's FMU has the variable (a recorded column is NaN
    # without it; a connection with an absent optional end is dropped, master/system/optional.py)
    optional: bool = False

    def __str__(self) -> str:  # a component that is not an identifier is quoted (master/system/names.py)
        return endpoint_text(self.component, self.variable)

    @classmethod
    def parse(cls, text: str, where: str) -> "Endpoint":
        optional = text.endswith("?")
        parts = split_endpoint(text[:-1] if optional else text)
        if parts is None:
            raise SystemDescriptionError([f"{where}: '{text}' is not of the form component.variable "
                                          "(a component name that is not an identifier in double quotes: "
                                          "'\"Thrust Allocation\".F1c')"])
        if "?" in parts[1]:  # 'a.x??' is no plain connection: one '?' at the end marks an optional end
            raise SystemDescriptionError([f"{where}: '{text}': a variable name has no '?'; one '?' at the end "
                                          "marks an optional end (comp.var?)"])
        return cls(parts[0], parts[1], optional)


@dataclass(frozen=True)
class Connection:
    source: Endpoint
    target: Endpoint
    transform: Transform | None = None  # SSP's value transformation (master/system/transforms.py)

    def __str__(self) -> str:  # as written, "?" kept: it is part of what the connection means
        mark = lambda e: "?" if e.optional else ""
        text = f"{self.source}{mark(self.source)} -> {self.target}{mark(self.target)}"
        return text + (SEPARATOR + str(self.transform) if self.transform is not None else "")

    @property
    def optional(self) -> bool:
        return self.source.optional or self.target.optional


@dataclass
class ComponentSpec:
    name: str
    fmu: Path
    parameters: dict[str, Any] = field(default_factory=dict)
    step_multiple: int = 1
    fmi_version: str = "2.0"   # which build "@fmus/NAME" means for this component
    sampled: bool | None = None  # samples its inputs at the start of its step; None: from its outputs' variability
    # the tolerance the FMU's own solver is given (fmi2SetupExperiment, fmi3EnterInitializationMode):
    # None: its DefaultExperiment's, as fmpy gives it; a number; "none": no tolerance given.
    # Not master.tolerance, the adaptive step control's error bound.
    relative_tolerance: float | str | None = None


@dataclass
class MasterSettings:
    step: float = 0.01
    stop_time: float = 10.0
    start_time: float = 0.0
    algorithm: str = "gauss-seidel"
    extrapolation: str = "zoh"
    order: list[str] = field(default_factory=list)  # fixed Gauss-Seidel order; derived when empty
    divergence_limit: float = 1e6
    kernel: str = "auto"  # the stepping loop: "native" (master/kernel), "python", "auto" (native when it can)
    # the co-simulation error estimate (master/execution/richardson.py): "none" or "richardson" (a second
    # pass at half the step); the order p it assumes; whether the series carries the pointwise
    # estimate; the component parameters that are the step (halved with it, e.g. a sample period)
    error_estimate: str = "none"
    error_order: float = 1.0
    error_series: bool = False
    step_parameters: list[str] = field(default_factory=list)
    # the communication step: "fixed", or "adaptive" (master/execution/adaptive.py: step doubling with FMU
    # state rollback, the local error on error_variables kept within tolerance over the run)
    step_control: str = "fixed"
    tolerance: float = 1e-3
    error_variables: list[str] = field(default_factory=list)
    # algebraic loops (master/execution/coupling.py, docs/algebraic-loops.md): "explicit" (a value in
    # a loop is the previous exchange's, as always) or "iterative" (the loop's tear variables solved
    # at initialisation and at every communication point by setting inputs and reading outputs);
    # the method, fixed-point (Gauss-Seidel with relaxation) or newton (finite-difference Jacobian,
    # Broyden updates); converged when every |residual| <= tolerance * (1 + |tear value|); the
    # inputs to tear ("comp.input"; empty: chosen from the dependency graph, master/system/tearing.py);
    # the scope: "point" (the loops solved at each communication point, no step redone) or "step"
    # (each step redone from saved FMU states until the values it was given are those it ends with)
    coupling: str = "explicit"
    coupling_scope: str = "point"
    coupling_method: str = "fixed-point"
    coupling_tolerance: float = 1e-10
    coupling_max_iterations: int = 100
    coupling_relaxation: float = 1.0
    tear: list[str] = field(default_factory=list)


@dataclass
class SystemSpec:
    name: str
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    master: MasterSettings
    record: list[Endpoint]
    output_interval: float
    source: str = "<memory>"
    raw: dict = field(default_factory=dict)
    # the optional connections left out because an end's FMU lacks the variable, each with
    # why (set by master/system/optional.py on the spec a run uses; recorded in its provenance)
    dropped: list[str] = field(default_factory=list)

    def set_value(self, endpoint: str, value: Any) -> None:
        """Override comp.param (or comp.fmu / comp.step_multiple, or master.X)."""
        comp, var = split_endpoint(endpoint) or (endpoint, "")
        if comp == "master":
            if not hasattr(self.master, var):
                raise SystemDescriptionError([f"master has no setting '{var}'"], self.source)
            setattr(self.master, var, value)
            return
        if comp not in self.components:
            raise SystemDescriptionError([f"--set {endpoint}: no component '{comp}' "
                                          f"(components: {', '.join(self.components)})"], self.source)
        spec = self.components[comp]
        if var == "fmu":
            spec.fmu = _resolve_fmu(str(value), Path.cwd(), spec.fmi_version)
        elif var == "step_multiple":
            spec.step_multiple = int(value)
        else:
            spec.parameters[var] = value


def merge(base: dict, over: dict, copy_base: bool = True) -> dict:
    """over merged into base, table by table. The result never shares over's values; with
    copy_base=False it shares base's untouched ones (cheap, for a base that is never changed)."""
    out = copy.deepcopy(base) if copy_base else dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value, copy_base)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _resolve_fmu(text: str, base_dir: Path, fmi_version: str) -> Path:
    if text.startswith("@fmus/"):
        return built_fmu(text[len("@fmus/"):], fmi_version)
    path = Path(text)
    return path if path.is_absolute() else (base_dir / path).resolve()


def read_toml(path: Path, schema: Table = SYSTEM, _chain: tuple[Path, ...] = ()) -> dict:
    """Read a TOML file with its `extends` chain resolved; FMU paths are made
    absolute relative to the file that names them. Every file of the chain is
    checked against `schema` as read (master/system/schema.py)."""
    path = Path(path).resolve()
    where = f"{_chain[-1]}: extends" if _chain else "file"
    if path in _chain:
        raise SystemDescriptionError([f"'extends' loops back to {path}"], str(_chain[0]))
    if path.suffix.lower() in (".ssp", ".ssd") or (path.is_dir() and (path / "SystemStructure.ssd").is_file()):
        return _read_ssp(path, schema, where)
    if path.is_dir():
        raise SystemDescriptionError([f"{where} {path} is a directory, expected a TOML file"])
    if path.suffix.lower() == ".fmu":  # read as text it would be a UTF-8 decoding error
        raise SystemDescriptionError([f"{where} {path} is an FMU, not a system: name it in a system TOML "
                                      f"([components.NAME] fmu = \"{path.name}\") or an SSP"])
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SystemDescriptionError([f"{where} {path} does not exist"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SystemDescriptionError([f"{where} {path} cannot be read: {exc}"]) from None
    except tomllib.TOMLDecodeError as exc:
        raise SystemDescriptionError([f"not valid TOML: {exc}"], str(path)) from None
    if _chain:  # a base's own tables (an experiment's design; any table of another kind of file) are not inherited
        for key in (*schema.own, *schema.elsewhere):
            data.pop(key, None)
    problems = schema_problems(data, schema)
    if problems:
        raise SystemDescriptionError(problems, str(path))
    for comp in data.get("components", {}).values():
        if isinstance(comp.get("fmu"), str) and not comp["fmu"].startswith("@"):
            comp["fmu"] = str(_resolve_fmu(comp["fmu"], path.parent, "2.0"))
    parent = data.pop("extends", None)
    if parent is None:
        return data
    base = read_toml(path.parent / parent, schema, (*_chain, path))
    for own in schema.own:
        base.pop(own, None)
    replaced = data.pop("replace", [])
    unknown = [k for k in replaced if k not in TOP_KEYS]
    if unknown:
        raise SystemDescriptionError([f"replace names {unknown}: expected some of {', '.join(TOP_KEYS)}"], str(path))
    for key in replaced:  # what this file states anew instead of merging into its base
        base.pop(key, None)
    own = data.get("connections")
    merged = merge(base, data)
    if own is not None and base.get("connections"):  # added to the base's wiring unless replaced
        merged["connections"] = list(base["connections"]) + [c for c in own if c not in base["connections"]]
    return merged


def _read_ssp(path: Path, schema: Table, where: str) -> dict:
    """An SSP (archive, .ssd or its folder) read into the dict a TOML file gives (master/ssp/read.py)."""
    from ..ssp.read import read_ssp

    if not path.exists():
        raise SystemDescriptionError([f"{where} {path} does not exist"])
    data = read_ssp(path)
    problems = schema_problems(data, schema)
    if problems:
        raise SystemDescriptionError(problems, str(path))
    return data


def _number(problems: list[str], where: str, value: Any, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        problems.append(f"{where} must be a number, got {value!r}")
        return 1.0
    if positive and not value > 0:
        problems.append(f"{where} must be positive, got {value!r}")
        return 1.0
    return float(value)


def parse_system(data: dict, source: str = "<memory>") -> SystemSpec:
    """Turn merged TOML data into a SystemSpec; every structural problem is listed at once."""
    problems: list[str] = []
    system = data.get("system", {})
    fmi_version = str(system.get("fmi_version", "2.0"))
    if fmi_version not in ("1.0", "2.0", "3.0"):
        problems.append(f"system.fmi_version must be \"1.0\", \"2.0\" or \"3.0\", got {fmi_version!r}")
    components: dict[str, ComponentSpec] = {}
    for name, raw in data.get("components", {}).items():
        if not isinstance(raw, dict) or "fmu" not in raw:
            problems.append(f"component '{name}' needs an 'fmu'")
            continue
        unknown = set(raw) - {"fmu", "parameters", "step_multiple", "fmi_version", "sampled", "relative_tolerance"}
        if unknown:
            problems.append(f"component '{name}': unknown keys {sorted(unknown)} "
                            "(expected fmu, parameters, step_multiple, fmi_version, sampled, relative_tolerance)")
        tolerance = raw.get("relative_tolerance")
        if tolerance is not None and tolerance != "none" and (
                isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not tolerance > 0):
            problems.append(f"component '{name}': relative_tolerance must be a positive number or \"none\" "
                            f"(no tolerance given to the FMU), got {tolerance!r}")
            tolerance = None
        sampled = raw.get("sampled")
        if sampled is not None and not isinstance(sampled, bool):
            problems.append(f"component '{name}': sampled must be true or false, got {sampled!r}")
            sampled = None
        version = str(raw.get("fmi_version", fmi_version))
        if version not in ("1.0", "2.0", "3.0"):  # before '@fmus/NAME' is looked for in a build that cannot exist
            problems.append(f"component '{name}': fmi_version must be \"1.0\", \"2.0\" or \"3.0\", got {version!r}")
            version = fmi_version if fmi_version in ("1.0", "2.0", "3.0") else "2.0"
        multiple = raw.get("step_multiple", 1)
        if isinstance(multiple, bool) or not isinstance(multiple, int) or multiple < 1:
            problems.append(f"component '{name}': step_multiple must be a positive integer, got {multiple!r}")
            multiple = 1
        components[name] = ComponentSpec(name=name, fmu=_resolve_fmu(str(raw["fmu"]), Path.cwd(), version),
                                         parameters=dict(raw.get("parameters", {})), step_multiple=multiple,
                                         fmi_version=version, sampled=sampled,
                                         relative_tolerance=float(tolerance) if isinstance(tolerance, (int, float))
                                         else tolerance)
    if not components:
        problems.append("no components")
    connections = []
    for text in data.get("connections", []):
        wiring, bar, rest = str(text).rpartition(SEPARATOR)
        if not bar or not rest.split() or rest.split()[0].split("=")[0] not in ("factor", "offset", "map", "enum"):
            wiring, rest = str(text), ""
        transform = parse_transform(rest, f"connection '{text}'", problems) if rest else None
        ends = split_connection(wiring)
        if ends is None or not all(ends):
            problems.append(f"connection '{text}' is not of the form 'comp.output -> comp.input'")
            continue
        try:  # 'b.?' (a "?" with no variable): this connection's problem, listed with the others
            connections.append(Connection(Endpoint.parse(ends[0], f"connection '{text}'"),
                                          Endpoint.parse(ends[1], f"connection '{text}'"), transform))
        except SystemDescriptionError as exc:
            problems.extend(exc.problems)
    raw_master = dict(data.get("master", {}))
    master = MasterSettings()
    for key, value in raw_master.items():
        if not hasattr(master, key):
            problems.append(f"master has no setting '{key}' (settings: {', '.join(vars(master))})")
        else:
            setattr(master, key, value)
    if not isinstance(master.order, list) or not all(isinstance(n, str) for n in master.order):
        problems.append(f"master.order must be a list of component names, got {master.order!r}")
        master.order = []
    master.step = _number(problems, "master.step", master.step)
    master.stop_time = _number(problems, "master.stop_time", master.stop_time)
    master.start_time = _number(problems, "master.start_time", master.start_time, positive=False)
    if master.algorithm not in ALGORITHMS:
        problems.append(f"master.algorithm must be one of {ALGORITHMS}, got {master.algorithm!r}")
    if master.extrapolation not in EXTRAPOLATIONS:
        problems.append(f"master.extrapolation must be one of {EXTRAPOLATIONS}, got {master.extrapolation!r}")
    if master.kernel not in KERNELS:
        problems.append(f"master.kernel must be one of {KERNELS}, got {master.kernel!r}")
    problems.extend(_estimate_problems(master, components))
    problems.extend(_coupling_problems(master, components))
    record = data.get("record", {})
    endpoints = []
    for text in record.get("variables", []):
        try:
            endpoints.append(Endpoint.parse(str(text), "record.variables"))
        except SystemDescriptionError as exc:
            problems.extend(exc.problems)
    interval = _number(problems, "record.interval", record.get("interval", master.step))
    if problems:
        raise SystemDescriptionError(problems, source)
    return SystemSpec(name=str(system.get("name", Path(source).stem)), components=components,
                      connections=connections, master=master, record=endpoints, output_interval=interval,
                      source=source, raw=data)


def _estimate_problems(master: MasterSettings, components: dict[str, ComponentSpec]) -> list[str]:
    """What is wrong with the estimate's settings (checked as the system is read)."""
    out = []
    if master.error_estimate not in ESTIMATES:
        out.append(f"master.error_estimate must be one of {ESTIMATES}, got {master.error_estimate!r}")
    order = master.error_order
    if isinstance(order, bool) or not isinstance(order, (int, float)) or not 0 < order < 20:
        out.append(f"master.error_order must be a number in (0, 20), got {order!r}")
    if master.step_control not in STEP_CONTROLS:
        out.append(f"master.step_control must be one of {STEP_CONTROLS}, got {master.step_control!r}")
    tol = master.tolerance
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        out.append(f"master.tolerance must be a positive number, got {tol!r}")
    if not isinstance(master.error_variables, list) or not all(
            isinstance(n, str) and (split_endpoint(n) or ("",))[0] in components for n in master.error_variables):
        out.append(f"master.error_variables must be a list of 'component.output' strings, got "
                   f"{master.error_variables!r}")
    if not isinstance(master.step_parameters, list):
        out.append(f"master.step_parameters must be a list of 'comp.parameter' strings, got "
                   f"{master.step_parameters!r}")
        return out
    for name in master.step_parameters:
        comp, param = split_endpoint(str(name)) or ("", "")
        if not param or comp not in components:
            out.append(f"master.step_parameters: '{name}' is not 'component.parameter' of a component "
                       f"({', '.join(components)})")
    return out


def _coupling_problems(master: MasterSettings, components: dict[str, ComponentSpec]) -> list[str]:
    """What is wrong with the iterative coupling's settings (checked as the system is read; whether
    master.tear names inputs on a loop needs the FMUs: master/system/tearing.py)."""
    out = []
    if master.coupling not in COUPLINGS:
        out.append(f"master.coupling must be one of {COUPLINGS}, got {master.coupling!r}")
    if master.coupling_method not in COUPLING_METHODS:
        out.append(f"master.coupling_method must be one of {COUPLING_METHODS}, got {master.coupling_method!r}")
    if master.coupling_scope not in COUPLING_SCOPES:
        out.append(f"master.coupling_scope must be one of {COUPLING_SCOPES}, got {master.coupling_scope!r}")
    tol = master.coupling_tolerance
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        out.append(f"master.coupling_tolerance must be a positive number, got {tol!r}")
    n = master.coupling_max_iterations
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        out.append(f"master.coupling_max_iterations must be a positive integer, got {n!r}")
    w = master.coupling_relaxation
    if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0 < w <= 2:
        out.append(f"master.coupling_relaxation must be a number in (0, 2], got {w!r}")
    if not isinstance(master.tear, list) or not all(
            isinstance(n, str) and n.partition(".")[0] in components and n.partition(".")[2] for n in master.tear):
        out.append(f"master.tear must be a list of 'component.input' strings of the system's components, got "
                   f"{master.tear!r}")
    return out


def load_system(path: Path | str, overrides: dict[str, Any] | None = None, schema: Table = SYSTEM) -> SystemSpec:
    """Read a system file and apply comp.param=value overrides (an experiment's
    tables are the campaign layer's: campaign.experiment reads those)."""
    spec = parse_system(read_toml(Path(path), schema), str(path))
    for key, value in (overrides or {}).items():
        spec.set_value(key, value)
    return spec
