"""Imported by the sweep's fork server only (exorun.app.forkserver.SESSION): what every worker's first
job would otherwise do for itself, done once, before the workers are forked.

Measured on a worker's first job against its later ones (2-core machine): ANTLR, under Hydra's
override parser and OmegaConf's interpolation grammar, builds its lexers' DFAs on first use in a
process (≈ 0.1 s); the image library a frame is saved with, the simulated participant's phrase
lexicon and the console's markup and character-width tables are loaded on first use. A forked
worker inherits all of it. Nothing here changes what a job computes: the same parsers, lexicon
and tables, only already warm.

The server's own exit skips the interpreter's teardown of everything it imported (a tenth of a
second at the end of every sweep, which waits for it): it holds nothing to flush or release, and
its workers never run its exit handlers (a forked child leaves with os._exit).
"""

from __future__ import annotations

import atexit
import io
import os
import sys

import PIL.Image
import PIL.PngImagePlugin  # a session saves its egocentric frames as PNG
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf
from rich.console import Console

from exorun.sim.speech import packaged_lexicon

# The shapes a sweep's job overrides take: a group choice, a value, a nested key, a boolean, null,
# a float, a list, a Hydra group.
OVERRIDES = [
    "user=p1",
    "seed=0",
    "track.laps=1",
    "ui.progress=False",
    "tracking=none",
    "bandit.alpha=0.5",
    "hardware.safety.watchdog_s=null",
    "bandit.scale_arms=[0,10,20]",
    "hydra/launcher=pool",
]


def warm() -> None:
    OverridesParser.create().parse_overrides(OVERRIDES)
    cfg = OmegaConf.create({"a": 1, "b": "${a}", "c": "${oc.select:a,null}", "d": "x_${a}_y", "e": "${.a}"})
    OmegaConf.to_container(cfg, resolve=True)
    packaged_lexicon()
    PIL.Image.init()
    # The console's markup, emoji and character-width tables, loaded on a first styled line.
    Console(file=io.StringIO(), width=80).print("[bold]warm[/] → :ok:")


warm()
if any("multiprocessing.forkserver import main" in arg for arg in sys.orig_argv):  # the server itself
    # Registered after multiprocessing's own exit handler, so run before it: the server has no
    # child of its own to join (it reaps its workers as they end) and nothing buffered.
    atexit.register(os._exit, 0)
