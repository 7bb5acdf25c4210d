"""One run of a sweep, in whichever process runs it (this one, a joblib worker, a Ray
worker): the config rebuilt from its dict, run into a root folder, reported, never raised."""

from __future__ import annotations

import importlib
import time
import traceback
from pathlib import Path
from typing import Any

from ..config import from_mapping
from ..rundir import run_dir

__all__ = ["Job", "run_one"]

Job = tuple[str, tuple[str, str, str], dict[str, Any], str, int]
"""``(kind, (module, config class, run function), config dict, root, torch threads)``."""


def run_one(kind: str, target: tuple[str, str, str], cfg_dict: dict[str, Any], root: str,
            torch_threads: int) -> dict[str, Any]:
    """One run in a worker process: build the config, run it, report (never raise)."""
    module, cls_name, fn_name = target
    t0 = time.perf_counter()
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    path = ""
    try:
        mod = importlib.import_module(module)
        cfg = from_mapping(getattr(mod, cls_name), cfg_dict)
        path = str(run_dir(root, kind, cfg))
        done = getattr(mod, fn_name)(Path(root), cfg)
        return {"ok": True, "path": str(done), "seconds": time.perf_counter() - t0}
    except Exception as e:  # a crashing run is reported, the sweep goes on
        return {"ok": False, "path": path, "config": cfg_dict,
                "error": "".join(traceback.format_exception_only(e)).strip(),
                "traceback": traceback.format_exc(), "seconds": time.perf_counter() - t0}
    finally:
        torch.set_num_threads(threads)
