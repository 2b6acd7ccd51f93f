"""Running the study's renders and references on a Ray cluster (`restir-study --ray [ADDRESS]`).

Each `restir reference` and `restir render` command becomes a Ray task that runs the renderer
binary on whichever node Ray picks, in a scratch folder laid out like the study's output
folder: the files the command reads (a render's reference) travel with the task, and every file
the command writes comes back to the driver, which writes it where a local run would have. So
nothing needs a shared file system; what every node does need is the renderer binary at the
same path as on the driver, and any scene file the study names (built-in scenes need nothing).
Probes, exports and the Mitsuba peer run on the driver. Resume, `commands.txt` and the progress
bars work as in a local study; the images are the same bit for bit (they depend on the seed,
frame, pixel and sample only), the timings are those of the node that ran each command.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path

__all__ = ["RayPool"]


def _files_under(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def _run_in_scratch(cmd: list[str], inputs: dict[str, bytes], depth: int) -> dict:
    """Runs cmd in a scratch copy of the output folder (depth levels below the scratch root, so
    that relative paths with '..' stay inside it); returns its exit status, stderr and the files it
    wrote, by their paths relative to the output folder."""
    import socket

    with tempfile.TemporaryDirectory(prefix="restir-ray-") as tmp:
        root = Path(tmp)
        cwd = root.joinpath(*[f"d{i}" for i in range(depth)], "out")
        cwd.mkdir(parents=True)
        for rel, data in inputs.items():
            p = (cwd / rel).resolve()
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        before = _files_under(root)
        # Folders the command writes into must exist, as they do in the driver's output folder.
        for i, a in enumerate(cmd[:-1]):
            if a == "--out":
                (cwd / cmd[i + 1]).resolve().parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        seconds = time.perf_counter() - t0
        outputs = {}
        for p in sorted(_files_under(root) - before):
            outputs[os.path.relpath(p, cwd)] = p.read_bytes()
    return {"returncode": proc.returncode, "stderr": proc.stderr, "outputs": outputs, "seconds": seconds,
            "node": socket.gethostname()}


class RayPool:
    """Ray tasks for commands; `address` None or "" starts (or joins) a local cluster."""

    def __init__(self, address: str | None, num_cpus_per_task: float = 1):
        import ray

        self.ray = ray
        if not ray.is_initialized():
            kwargs = {"include_dashboard": False, "log_to_driver": False}
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(**kwargs)
        self.task = ray.remote(num_cpus=num_cpus_per_task)(_run_in_scratch)
        self.pending: list = []  # (future, on_done)

    @staticmethod
    def depth_of(cmd: list[str]) -> int:
        """How many '..' the command's relative paths climb."""
        d = 0
        for a in cmd:
            parts = Path(a).parts
            n = 0
            while n < len(parts) and parts[n] == "..":
                n += 1
            d = max(d, n)
        return d

    def submit(self, cmd: list[str], out_dir: Path, inputs: list[Path], on_done) -> None:
        """Sends cmd (run in out_dir) with the files `inputs`; on_done(result) when it finishes."""
        data = {os.path.relpath(p, out_dir): Path(p).read_bytes() for p in inputs}
        fut = self.task.remote([str(c) for c in cmd], data, self.depth_of([str(c) for c in cmd]) + 1)
        self.pending.append((fut, on_done))

    def wait_all(self, on_each=None) -> None:
        """Waits for every submitted task, calling its on_done (and on_each) as each finishes."""
        futures = {f: cb for f, cb in self.pending}
        self.pending = []
        while futures:
            done, _ = self.ray.wait(list(futures), num_returns=1)
            for f in done:
                cb = futures.pop(f)
                cb(self.ray.get(f))
                if on_each:
                    on_each()
