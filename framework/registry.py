"""The plugin registry: the only module that touches pluggy.

Plugins are found through the ``mpsph`` entry-point group (the built-ins are registered there like
any third-party package). A hook implementation whose name matches no specification fails at
start-up; a plugin can be blocked by its entry-point name, in code or through the environment
variable ``MPSPH_BLOCK_PLUGINS`` (comma-separated), and ``MPSPH_ALLOW_PLUGINS`` (comma-separated)
makes the third-party entry points an allow-list: only those named load (the built-ins, installed
by the mpsph distribution itself, always load unless blocked).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import metadata
from typing import Any, Iterable

import pluggy

from . import hookspecs
from .components import KINDS, Component
from .errors import PluginError, nearest
from .params import ParamInfo, describe

GROUP = "mpsph"
BLOCK_ENV = "MPSPH_BLOCK_PLUGINS"
ALLOW_ENV = "MPSPH_ALLOW_PLUGINS"


@dataclass(frozen=True)
class PluginInfo:
    """A loaded plugin: its name, module, the distribution that installed it, and whether it is built in."""

    name: str
    module: str
    distribution: str | None
    builtin: bool
    components: tuple[tuple[str, str], ...] = field(default=())


def _builtin_dist(ep: metadata.EntryPoint) -> bool:
    """The entry point was installed by the mpsph distribution itself (a built-in plugin)."""
    dist = getattr(ep, "dist", None)
    return dist is not None and dist.name == "mpsph"


class Registry:
    """Components of every kind, collected from the installed plugins.

    ``Registry()`` loads the entry points; ``plugins`` adds objects or modules directly (tests,
    notebooks); ``blocked`` names entry points not to load (added to ``MPSPH_BLOCK_PLUGINS``).
    """

    def __init__(self, *, blocked: Iterable[str] = (), plugins: Iterable[Any] = (),
                 entry_points: bool = True) -> None:
        pm = pluggy.PluginManager(GROUP)
        pm.add_hookspecs(hookspecs)
        env = [b.strip() for b in os.environ.get(BLOCK_ENV, "").split(",") if b.strip()]
        blocked = set(blocked) | set(env)
        if entry_points and os.environ.get(ALLOW_ENV) is not None:
            allowed = {a.strip() for a in os.environ[ALLOW_ENV].split(",") if a.strip()}
            blocked |= {ep.name for ep in metadata.entry_points(group=GROUP)
                        if not _builtin_dist(ep) and ep.name not in allowed}
        self.blocked = tuple(sorted(blocked))
        for name in self.blocked:
            pm.set_blocked(name)
        try:
            if entry_points:
                pm.load_setuptools_entrypoints(GROUP)
            for plugin in plugins:
                pm.register(plugin)
            pm.check_pending()
        except pluggy.PluginValidationError as exc:
            raise PluginError(f"plugin {exc.plugin!r} is invalid: {exc}") from exc
        self._pm = pm
        self._components: dict[str, dict[str, type[Component]]] = {k: {} for k in KINDS}
        self._origin: dict[tuple[str, str], str] = {}
        self._collect()

    def _collect(self) -> None:
        for hook_name, kind in hookspecs.HOOK_KINDS.items():
            hook = getattr(self._pm.hook, hook_name)
            for impl in hook.get_hookimpls():
                provided = impl.function() or []
                plugin_name = self._pm.get_name(impl.plugin) or repr(impl.plugin)
                for cls in provided:
                    self._add(kind, cls, plugin_name)

    def _add(self, kind: str, cls: type, plugin_name: str) -> None:
        base = KINDS[kind]
        if not (isinstance(cls, type) and issubclass(cls, base)):
            raise PluginError(f"plugin {plugin_name!r} returned {cls!r} from its {kind} hook; "
                              f"expected a subclass of mpsph.{base.__name__}")
        name = getattr(cls, "name", None)
        if not isinstance(name, str) or not name:
            raise PluginError(f"plugin {plugin_name!r}: {cls.__qualname__} has no 'name'")
        if name in self._components[kind]:
            other = self._origin[(kind, name)]
            raise PluginError(f"{kind} {name!r} is provided twice: by {other!r} and by {plugin_name!r}")
        try:
            describe(cls.Params)  # every parameter must declare its unit
        except TypeError as exc:
            raise PluginError(f"plugin {plugin_name!r}: {exc}") from None
        self._components[kind][name] = cls
        self._origin[(kind, name)] = plugin_name

    def names(self, kind: str) -> list[str]:
        return sorted(self._components[kind])

    def components(self, kind: str) -> dict[str, type[Component]]:
        return dict(self._components[kind])

    def get(self, kind: str, name: str) -> type[Component]:
        """The component class of a kind by name; an unknown name is an error naming the nearest one."""
        if kind not in self._components:
            raise PluginError(f"unknown component kind {kind!r}; {nearest(kind, KINDS)}")
        try:
            return self._components[kind][name]
        except KeyError:
            raise PluginError(f"unknown {kind} {name!r}; {nearest(name, self._components[kind])}") from None

    def create(self, kind: str, name: str, **values: Any) -> Component:
        return self.get(kind, name)(**values)

    def origin(self, kind: str, name: str) -> str:
        return self._origin[(kind, name)]

    def parameters(self, kind: str, name: str) -> list[ParamInfo]:
        return describe(self.get(kind, name).Params)

    def plugins(self) -> list[PluginInfo]:
        dists = _entry_point_distributions()
        out = []
        for name, plugin in self._pm.list_name_plugin():
            if plugin is None:  # a blocked name
                continue
            module = getattr(plugin, "__name__", type(plugin).__name__)
            dist = dists.get(name)
            comps = tuple((k, n) for (k, n), o in sorted(self._origin.items()) if o == name)
            out.append(PluginInfo(name, module, dist, dist == "mpsph", comps))
        return sorted(out, key=lambda p: (not p.builtin, p.name))


@lru_cache(maxsize=1)
def _entry_point_distributions() -> dict[str, str]:
    return {ep.name: (ep.dist.name if ep.dist else None) for ep in metadata.entry_points(group=GROUP)}


_default: Registry | None = None


def default_registry() -> Registry:
    """The registry of the installed plugins, loaded once per process."""
    global _default
    if _default is None:
        _default = Registry()
    return _default
