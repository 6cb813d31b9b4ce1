"""The live explorer: a local web page of the squat jump (``drake-jump explore``).

>>> import drake_jump
>>> server = drake_jump.explore()            # serves http://127.0.0.1:8050/ in a thread
>>> server.stop()

In a Jupyter notebook ``drake_jump.explore(inline=True)`` shows the page in the cell.
The web library (Dash) is imported only when the explorer is started.
"""

from __future__ import annotations

from typing import Any


def explore(
    model: str = "revised",
    port: int = 8050,
    host: str = "127.0.0.1",
    *,
    inline: bool = False,
    block: bool = False,
    meshcat: bool = False,
) -> Any:
    """Start the explorer of parameter set ``model`` (a name or a YAML file) on
    ``host:port`` (0: a free port). Returns the running
    :class:`~drake_jump.explorer.app.Server` (serving from a thread; ``server.stop()``
    ends it), or with ``block`` serves until Ctrl-C. With ``inline`` (Jupyter) the
    page is also shown in the notebook cell as an iframe."""
    from drake_jump.explorer.app import Server, create_app, warm_up
    from drake_jump.explorer.engine import ExploreState, JumpEngine

    engine = JumpEngine(extra_sets=[model])
    warm_up(engine, ExploreState(parameter_set=model))
    viewer = None
    url = None
    if meshcat:
        from drake_jump.explorer.meshcat_view import MeshcatView

        viewer = MeshcatView(engine, ExploreState(parameter_set=model))
        url = viewer.url
    app = create_app(model, engine, meshcat_url=url, meshcat_view=viewer)
    server = Server(app, host, port)
    server.meshcat = viewer
    if block:
        try:
            server.serve_forever()
        finally:
            server.stop()
        return server
    server.start()
    if inline:
        from IPython.display import IFrame, display

        display(IFrame(server.url, width="100%", height=900))
    return server
