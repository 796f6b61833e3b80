"""The client of the line protocol (docs/dask.md): reads the run's settings and groups of
experiments as JSON lines on stdin (each group ends with an ``end`` line; the client stays up
until its input ends), runs them in batches on a Dask cluster (a LocalCluster or
an existing scheduler) and writes one JSON line per result to stdout as each batch finishes.

Every experiment's result is written exactly once: a batch whose worker dies is run again
elsewhere by the scheduler (``retries``), and its results are written when it finishes. A batch
that fails on the cluster gives a failed result for each of its experiments. A scheduler that
cannot be reached, or is lost, ends the run with an ``error`` line and exit status 3 within
``timeout`` seconds.
"""

import json
import logging
import os
import sys
import time

from qzs_dask import PROTOCOL


def emit(obj):
    """One protocol line on stdout."""
    sys.stdout.write(json.dumps(obj, separators=(",", ":")) + "\n")
    sys.stdout.flush()


def fail(message, code=3):
    emit({"error": message})
    return code


def read_header(stream):
    """The run's settings (the first line)."""
    header = json.loads(stream.readline() or "{}")
    if header.get("protocol") != PROTOCOL:
        raise ValueError(f"protocol {header.get('protocol')!r}: this client speaks {PROTOCOL}")
    return header


def read_group(stream):
    """The experiments up to the next ``end`` line; ``None`` where the input ends first with
    no experiment (the caller is done)."""
    experiments = []
    for line in stream:
        msg = json.loads(line)
        if msg.get("end"):
            return experiments
        experiments.append(msg)
    if experiments:
        raise ValueError("the input ended before its end line")
    return None


def connect(header):
    """A distributed Client on a LocalCluster (``local``) or the scheduler's address."""
    from distributed import Client, LocalCluster

    target = header.get("scheduler", "local")
    timeout = float(header.get("timeout", 30))
    if target == "local":
        workers = header.get("workers") or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        return Client(cluster, timeout=timeout), cluster
    return Client(target, timeout=timeout), None


def batches(experiments, size):
    return [experiments[i:i + size] for i in range(0, len(experiments), size)]


def run(client, header, experiments, fmu=None):
    """Submits the batches and writes each result line as its batch finishes; returns the
    number of results written and the FMU's future on the cluster (sent once a session)."""
    from distributed import wait
    from qzs_dask.worker import run_batch

    if fmu is None:
        with open(header["fmu"], "rb") as f:
            fmu = client.scatter(f.read(), broadcast=True, hash=True)
    groups = batches(experiments, max(1, int(header.get("batch", 16))))
    retries = int(header.get("retries", 3))
    pending = {client.submit(run_batch, fmu, g, retries=retries, pure=False): g for g in groups}
    written, timeout = 0, float(header.get("timeout", 30))
    lost_since = None
    while pending:
        try:
            done, _ = wait(list(pending), timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished within the poll
            done = set()
        if not done:
            # The client reconnects on its own for a while; past the timeout it is lost.
            if client.status == "running":
                lost_since = None
            else:
                lost_since = lost_since or time.monotonic()
                if client.status == "closed" or time.monotonic() - lost_since > timeout:
                    raise ConnectionError(f"the scheduler was lost (client status {client.status})")
            continue
        for fut in done:
            group = pending.pop(fut)
            if fut.status == "finished":
                results = fut.result()
            else:
                why = repr(fut.exception())
                results = [{"id": e["id"], "ok": False, "message": f"the batch failed on the cluster: {why}"} for e in group]
            for r in results:
                emit(r)
                written += 1
    return written, fmu


def main(argv=None):
    """Reads the header and the first group, connects, then runs each group of experiments
    (the tuner sends one per gain point over one session) until the input ends."""
    try:
        header = read_header(sys.stdin)
        group = read_group(sys.stdin)
    except (ValueError, json.JSONDecodeError) as e:
        return fail(f"bad request: {e}", 2)
    if group is None:
        return fail("bad request: the input ended before its end line", 2)
    target = header.get("scheduler", "local")
    try:
        client, cluster = connect(header)
    except Exception as e:  # OSError, TimeoutError from distributed
        return fail(f"cannot reach the Dask scheduler {target}: {e}")
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        emit({"ready": {"scheduler": client.scheduler.address, "workers": workers}})
        fmu = None
        while group is not None:
            written, fmu = run(client, header, group, fmu)
            emit({"done": {"results": written}})
            try:
                group = read_group(sys.stdin)
            except (ValueError, json.JSONDecodeError) as e:
                return fail(f"bad request: {e}", 2)
        return 0
    except Exception as e:
        return fail(f"the Dask run stopped: {type(e).__name__}: {e}")
    finally:
        try:
            client.close(timeout=5)
            if cluster is not None:
                cluster.close(timeout=5)
        except Exception:
            pass


if __name__ == "__main__":
    raise SystemExit(main())
