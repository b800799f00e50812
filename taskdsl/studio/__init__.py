"""Stage 8: ``taskdsl studio``, a local web page to watch, tune and edit a spec live.

The server (:mod:`taskdsl.studio.server`) runs the compiled controller against the spec's
MuJoCo scene in real time (:mod:`taskdsl.studio.session`) and streams task values, bounds,
slacks and joint limits to the page over a websocket; the page's sliders set runtime
parameters, its editor recompiles and hot-swaps the controller. It listens on 127.0.0.1
only and answers only requests carrying its random token (:mod:`taskdsl.studio.security`).
"""
