"""What every node shares: parameters declared from :class:`~cryocooler_ros.paramspec.ParamSpec` tuples, and
the ``main()`` loop (EventsExecutor, clean exit on SIGINT/SIGTERM between callbacks, refusal to start on bad
configuration).

Parameters follow STYLE.md: each is declared with a descriptor (description with unit and range, read-only
where structural); a set request is validated in the on-set callback and refused with a reason, and applied in
the post-set callback only once accepted, so the parameter server and the live core never disagree.
"""

from __future__ import annotations

import math
import os
import signal
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import rclpy
import rclpy.experimental
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ..errors import ConfigError, RangeError
from ..paramspec import ParamSpec, check_value

__all__ = ["SpecParameters", "check_params_files", "run_node"]

_ROS_TYPES = {
    "float": Parameter.Type.DOUBLE,
    "int": Parameter.Type.INTEGER,
    "bool": Parameter.Type.BOOL,
    "str": Parameter.Type.STRING,
    "float_array": Parameter.Type.DOUBLE_ARRAY,
    "str_array": Parameter.Type.STRING_ARRAY,
}
_BUILTIN = {"use_sim_time", "start_type_description_service"}


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    desc = ParameterDescriptor(
        description=f"{spec.description} ({spec.describe_range()})",
        read_only=spec.read_only,
        type=_ROS_TYPES[spec.kind].value,
    )
    if spec.kind == "float" and (spec.min is not None or spec.max is not None):
        lo = -math.inf if spec.min is None else float(spec.min)
        hi = math.inf if spec.max is None else float(spec.max)
        desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif spec.kind == "int" and spec.min is not None and spec.max is not None:
        desc.integer_range = [IntegerRange(from_value=int(spec.min), to_value=int(spec.max), step=0)]
    return desc


def _to_ros(spec: ParamSpec, value: Any) -> Any:
    return [float(v) for v in value] if spec.kind == "float_array" else value


class SpecParameters:
    """Declares a node's parameters from specs and keeps a validated copy of their values.

    Parameters
    ----------
    node
        The node to declare on.
    specs
        The concern's parameter specs.
    cross_check
        Optional ``f(candidate: dict) -> None`` raising ``RangeError``/``ConfigError`` for cross-field rules
        (e.g. ``min < max``); called with the full candidate set before anything is applied.
    on_change
        Optional ``f(changed: dict) -> None`` called after an accepted run-time change.
    delegate, delegated
        Parameters named in ``delegated`` are telecommands: any value type reaches ``delegate(name, value) ->
        (accepted, reason)``, which verifies and applies it (the gateway's TC dispatcher).

    Raises
    ------
    ConfigError, RangeError
        At construction, for an unknown override (a misspelt ``-p`` or params-file key) or a bad value, naming
        the key; the node should then refuse to start (:func:`run_node` does).
    """

    def __init__(
        self,
        node: Node,
        specs: Iterable[ParamSpec],
        *,
        cross_check: Callable[[dict[str, Any]], None] | None = None,
        on_change: Callable[[dict[str, Any]], None] | None = None,
        delegate: Callable[[str, Any], tuple[bool, str]] | None = None,
        delegated: Iterable[str] = (),
    ) -> None:
        self._node = node
        self._delegate = delegate
        self._delegated = set(delegated)
        self._specs = {s.name: s for s in specs}
        self._cross_check = cross_check
        self._on_change = on_change
        overrides: Mapping[str, Parameter] = getattr(node, "_parameter_overrides", {})
        unknown = sorted(n for n in overrides if n not in self._specs and n not in _BUILTIN)
        if unknown:
            raise ConfigError(
                f"{node.get_name()}: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(self._specs))}"
            )
        values: dict[str, Any] = {}
        for name, spec in self._specs.items():
            raw = overrides[name].value if name in overrides else spec.default
            values[name] = check_value(spec, raw)
        if cross_check:
            cross_check(dict(values))
        self.values = values
        for name, spec in self._specs.items():
            desc = _descriptor(spec)
            if name in self._delegated:  # any type reaches the delegate, so a wrong type is counted there
                desc = ParameterDescriptor(description=desc.description, dynamic_typing=True)
            node.declare_parameter(name, _to_ros(spec, values[name]), desc, ignore_override=True)
        # Registered after declaring: the declared values are already checked above.
        node.add_pre_set_parameters_callback(self._coerce_callback)
        node.add_on_set_parameters_callback(self._validate_callback)
        node.add_post_set_parameters_callback(self._apply_callback)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _coerce_callback(self, params: list[Parameter]) -> list[Parameter]:
        """Accept an integer for a float parameter (``ros2 param set /controller kp 10``)."""
        out = []
        for p in params:
            spec = self._specs.get(p.name)
            if spec and spec.kind == "float" and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def _validate_callback(self, params: list[Parameter]) -> SetParametersResult:
        candidate = dict(self.values)
        for p in params:
            if p.name in self._delegated and self._delegate is not None:
                if len(params) != 1:
                    return SetParametersResult(successful=False, reason=f"{p.name}: set one telecommand at a time")
                ok, reason = self._delegate(p.name, p.value)
                return SetParametersResult(successful=ok, reason=reason)
            spec = self._specs.get(p.name)
            if spec is None:
                continue  # builtin parameters (use_sim_time) are rclpy's business
            try:
                candidate[p.name] = check_value(spec, list(p.value) if isinstance(p.value, tuple) else p.value)
            except (ConfigError, RangeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if self._cross_check:
            try:
                self._cross_check(candidate)
            except (ConfigError, RangeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_callback(self, params: list[Parameter]) -> None:
        changed = {}
        for p in params:
            spec = self._specs.get(p.name)
            if p.name in self._delegated:
                self.values[p.name] = p.value  # already applied by the delegate
            elif spec is not None:
                changed[p.name] = check_value(spec, list(p.value) if isinstance(p.value, tuple) else p.value)
        if not changed:
            return
        self.values.update(changed)
        if self._on_change:
            self._on_change(changed)


def check_params_files(argv: list[str], node_name: str, specs: Iterable[ParamSpec]) -> None:
    """Validate every ``--params-file`` of a command line against the node's specs (ConfigError/RangeError).

    rcl merges several params files itself and, for a wrong-typed key in a later file, may keep the earlier
    value without a word; checking each file here first makes every bad value a refusal naming file and key.
    """
    from ..config import read_yaml
    from ..paramspec import flatten

    by_name = {s.name: s for s in specs}
    files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--params-file"]
    for path in files:
        data = read_yaml(path)
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a mapping of node names, got {type(data).__name__}")
        for key in (node_name, "/" + node_name, "/**"):
            section = data.get(key)
            if not isinstance(section, dict):
                continue
            params = section.get("ros__parameters", {})
            if not isinstance(params, dict):
                raise ConfigError(f"{path}: '{key}.ros__parameters' must be a mapping")
            for pname, value in flatten(params).items():
                if pname in _BUILTIN:
                    continue
                spec = by_name.get(pname)
                if spec is None:
                    if key == "/**":
                        continue  # wildcard sections may hold other nodes' parameters
                    raise ConfigError(f"{path}: unknown parameter {pname}; known: {', '.join(sorted(by_name))}")
                try:
                    check_value(spec, value)
                except (ConfigError, RangeError) as exc:
                    raise type(exc)(f"{path}: {exc}") from None


PROFILE_ENV = "CRYOCOOLER_PROFILE_DIR"
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: How long one ``spin_once`` may block: a stop signal is seen within this (s).
_SPIN_TIMEOUT_S = 0.05
_CPU_AT_START = 0.0


def start_profile() -> Any:
    """A running ``cProfile.Profile`` when ``$CRYOCOOLER_PROFILE_DIR`` is set (a developer aid), else None.

    With ``$CRYOCOOLER_PROFILE_DIR_CPU_ONLY`` also set, only the process's CPU seconds are written (no profiler).
    """
    import os
    import time

    if not os.environ.get(PROFILE_ENV):
        return None
    global _CPU_AT_START
    _CPU_AT_START = time.process_time()
    if os.environ.get(PROFILE_ENV + "_CPU_ONLY"):
        return False  # CPU seconds only, no cProfile overhead
    import cProfile

    profiler = cProfile.Profile(time.process_time)  # CPU time: waiting in spin_once is not counted
    profiler.enable()
    return profiler


def stop_profile(profiler: Any, name: str) -> None:
    """Stop ``profiler`` and dump its stats to ``$CRYOCOOLER_PROFILE_DIR/<name>-<pid>.prof`` (plus CPU seconds)."""
    if profiler is None:
        return
    import os
    import time

    out = os.environ[PROFILE_ENV]
    os.makedirs(out, exist_ok=True)
    base = os.path.join(out, f"{name}-{os.getpid()}")
    if profiler:
        profiler.disable()
        profiler.dump_stats(base + ".prof")
    with open(base + ".cpu", "w") as f:
        f.write(f"{time.process_time() - _CPU_AT_START:.3f}\n")  # CPU s while spinning (bring-up excluded)


def run_node(factory: Callable[[], Node], name: str, args: list[str] | None = None, *, fast_exit: bool = True
             ) -> int:
    """Create the node from ``factory`` and spin it until SIGINT/SIGTERM; return the process exit status.

    A configuration error (bad params file, unknown or out-of-range parameter) is printed as one line naming
    the key and gives exit status 2, never a traceback. ``factory.SPECS``, if present, are checked against each
    ``--params-file`` before rclpy starts. After a clean shutdown the process ends right there (``os._exit``) unless
    ``fast_exit`` is false (for a caller that is not a node's own process).
    """
    specs = getattr(factory, "SPECS", None)
    if specs is not None:
        try:
            check_params_files(list(sys.argv[1:] if args is None else args), name, specs)
        except (ConfigError, RangeError) as exc:
            print(f"{name}: refusing to start: {exc}", file=sys.stderr)
            return 2
    try:
        # SIGINT/SIGTERM only raise a flag, checked between callbacks: with rclpy's own handlers the context went
        # down (or KeyboardInterrupt was raised) in the middle of a callback, which then failed and was logged FATAL.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl refuses a malformed --params-file or --ros-args here
        print(f"{name}: refusing to start: invalid ROS arguments: {exc}", file=sys.stderr)
        return 2
    stop: list[int] = []  # the signal that asked to stop
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.append(signum)) for sig in _STOP_SIGNALS}
    node = None
    try:
        try:
            node = factory()
        except (ConfigError, RangeError) as exc:
            print(f"{name}: refusing to start: {exc}", file=sys.stderr)
            return 2
        except rclpy.exceptions.ParameterException as exc:
            print(f"{name}: refusing to start: {exc}", file=sys.stderr)
            return 2
        executor = rclpy.experimental.EventsExecutor()
        executor.add_node(node)
        # A spin_once loop, not executor.spin(): measured here, the EventsExecutor's spin() neither fires timers
        # created before add_node nor returns on SIGINT/SIGTERM.
        profiler = start_profile()
        try:
            while not stop and rclpy.ok():
                executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            stop_profile(profiler, name)
        executor.shutdown()
        node.destroy_node()
        node = None
        rclpy.try_shutdown()
        rclpy.get_default_context().destroy()  # the DDS participant (and its shared memory) goes here
        if fast_exit:
            # ROS is shut down and every DDS entity destroyed: skip the interpreter's teardown of the imported
            # modules (measured ~0.2 s per node, the longest part of stopping a graph).
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
