"""``harvest-arm view``: scenes, plans, executions and workspaces in a browser 3D viewer.

Built on viser (its web client ships in the wheel: no network needed). Not to be confused
with :mod:`planning.picking.view`, which plans camera views for an eye-in-hand camera.

    from planning.view import show
    viewer = show("orchard.yaml", plan="plan.json", arm="ur5e")   # serves; viewer.url
    export_html("view.html", "orchard.yaml", plan="plan.json")    # a file that opens alone
"""

from planning.view.api import ViewInputs, export_html, load_inputs, show

__all__ = ["ViewInputs", "export_html", "load_inputs", "show"]
