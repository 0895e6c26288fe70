"""Reports: figures and files, always written atomically; one view per command (:mod:`.views`).

The views are exported here and imported when first used (``import cmsoc.report`` stays light: the
command line checks its output folders through :mod:`.files` before any stage has loaded numpy).
"""

__all__ = ["ControlView", "ExportView", "ManeuverView", "ModesView", "SearchCommandView", "SearchView",
           "StructuralView", "VerifyView"]


def __getattr__(name: str):
    if name == "SearchView":
        from .search_view import SearchView
        return SearchView
    if name in __all__:
        from . import views
        return getattr(views, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
