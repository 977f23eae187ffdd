"""``data=rosbag``: a :class:`~hriml.data.datamodule.ForecastDataModule` whose sequences are a skeleton topic of a
ROS 2 / ROS 1 recording (``hriml-evaluate ckpt=<model> data=rosbag data.path=<bag> data.topics.poses=/skeleton``).

The bag's keys (``path``, ``topics``, ``bag_layout``, ``joint_order``, ``stamps``; ``conf/data/rosbag.yaml``) go
into the data config that :func:`hriml.data.datamodule.load_sources` reads (``source: rosbag``, read by
:func:`hriml.data.rosbag.bag_sequences`); every other key is the ForecastDataModule's.
"""

from __future__ import annotations

from collections.abc import Sequence

from hriml.data.datamodule import ForecastDataModule
from hriml.data.rosbag import STAMPS

__all__ = ["RosbagDataModule"]


class RosbagDataModule(ForecastDataModule):
    """Forecasting windows of a recording's skeleton topic (``topics["poses"]``, ``geometry_msgs/msg/PoseArray``
    in ``bag_layout`` / ``joint_order``, stamped by ``stamps``: ``header`` or ``log``); test data unless
    ``val_files`` / ``test_files`` name the bag. ``topics["detections"]`` (the people tracker's topics) is kept
    for :func:`hriml.data.rosbag.read_detections` and not used for forecasting."""

    def __init__(self, path: str, topics: dict | None = None, bag_layout: str = "UPPER8",
                 joint_order: Sequence[str] | None = None, stamps: str = "header", source: str = "rosbag", **kw):
        if source != "rosbag":
            raise ValueError(f"data.source={source!r}: RosbagDataModule reads source 'rosbag' only")
        if stamps not in STAMPS:
            raise ValueError(f"data.stamps={stamps!r}: expected one of {list(STAMPS)}")
        kw["paths"] = kw.get("paths") or [path]
        super().__init__(source="rosbag", **kw)
        self.cfg.update(path=str(path), topics=dict(topics or {}), bag_layout=bag_layout,
                        joint_order=list(joint_order) if joint_order else None, stamps=stamps)
