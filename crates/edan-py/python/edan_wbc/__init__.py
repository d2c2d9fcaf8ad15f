"""edan_wbc: analysis of EDAN whole-body control runs.

- ``edan_wbc.Model.from_urdf(path=None, root="fixed")``: the EDAN model (forward kinematics,
  frame Jacobians, M, C, g, RNEA, platform odometry), numpy in and out, with batch variants.
- ``edan_wbc.read_log(path)``: an MCAP recording decoded (in Rust) into numpy columns per
  channel; ``.to_pandas(channel)``.
- ``edan_wbc.run_scenario(path, seed=None, overrides=None, record=None, variation=None,
  closer_share=0.5, ros2=False)``: a scenario run in this process with the GIL released; returns plain
  data (metrics, verdict, the variation). ``overrides`` sets configuration, scenario and
  scene keys (``"scene.door.closer_torque": 20.0``); ``variation=(index, sweep_seed)`` is run
  ``index`` of ``edan sweep --seed sweep_seed``, so a sweep can be mapped over any engine
  (Dask: ``client.map(lambda i: edan_wbc.run_scenario("door", variation=(i, 1)), range(500))``);
  ``ros2=True`` records in ROS 2 form (what ``rosbags`` and ``ros2 bag`` read).
"""
from __future__ import annotations

import warnings

from ._edan import Model, channel_fields, default_urdf, run_scenario
from ._edan import _read_log

__all__ = ["Model", "Log", "read_log", "run_scenario", "channel_fields", "default_urdf"]


class Log:
    """A decoded recording: ``log["/state"]["eta"]`` is an (N, 2) float64 array;
    ``log.channels`` lists the topics; ``log.metadata`` holds the run's configuration,
    scene and scenario texts, seed and clock; ``log.truncated`` says why reading stopped
    early (a daemon killed mid-run), or is None."""

    def __init__(self, path, channels, metadata, truncated):
        self.path = str(path)
        self._channels = channels
        self.metadata = metadata
        self.truncated = truncated

    @property
    def channels(self):
        return sorted(self._channels)

    def __getitem__(self, topic):
        try:
            return self._channels[topic]
        except KeyError:
            raise KeyError(f"{self.path} has no channel {topic!r}; channels: {', '.join(self.channels)}") from None

    def __contains__(self, topic):
        return topic in self._channels

    def __repr__(self):
        n = {t: len(next(iter(c.values()))) for t, c in self._channels.items()}
        return f"edan_wbc.Log({self.path!r}, {n})"

    def to_pandas(self, topic):
        """One channel as a pandas DataFrame: scalar fields as columns, array fields as
        ``name[0]``, ``name[1]``, ...; indexed by time in seconds."""
        import pandas as pd

        cols = {}
        for name, arr in self[topic].items():
            if arr.ndim == 1:
                cols[name] = arr
            else:
                for k in range(arr.shape[1]):
                    cols[f"{name}[{k}]"] = arr[:, k]
        df = pd.DataFrame(cols)
        if "time_ns" in df:
            df.index = pd.Index(df["time_ns"].to_numpy() * 1e-9, name="t")
        return df


def read_log(path) -> Log:
    """Decode an MCAP recording of ``edan daemon`` or ``edan sim run``. A truncated file
    (daemon killed) reads up to its last complete chunk, with a warning."""
    channels, metadata, truncated = _read_log(str(path))
    if truncated:
        warnings.warn(truncated, RuntimeWarning, stacklevel=2)
    return Log(path, channels, metadata, truncated)
