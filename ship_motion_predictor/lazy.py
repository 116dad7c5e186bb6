"""Lazy re-exports for the packages' ``__init__`` (PEP 562): a public name is imported from its
module on first use, so importing a package stays cheap (no scipy, no rclpy)."""

import sys

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: dict[str, str]) -> tuple:
    """(``__getattr__``, ``__dir__``) for ``package``, whose public names ``exports`` maps to
    the modules defining them (relative to the package, e.g. ``".engine.setup"``)."""

    def __getattr__(name: str):
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        import importlib  # here: importing a package stays as cheap as it can

        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)  # found directly from now on
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
