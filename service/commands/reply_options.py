"""The reply-output options `corridor plan` and `corridor request` share (same names, same meaning)."""

from __future__ import annotations

import argparse


def add_reply_options(p: argparse.ArgumentParser) -> None:
    """Add ``--poses``, ``--spacing``, ``--output``, ``--frame-id``, ``--vda-version`` and ``--order-id``."""
    p.add_argument(
        "--poses",
        choices=["sampled", "none"],
        default="sampled",
        help="sampled poses in the reply besides the exact geometry (default: sampled)",
    )
    p.add_argument("--spacing", type=float, default=None, help="pose spacing in metres (default: the plant's)")
    p.add_argument(
        "--output",
        choices=["plan", "vda5050", "nav_msgs"],
        default="plan",
        help="vda5050: print a VDA 5050 order (JSON); nav_msgs: write a CDR nav_msgs/msg/Path (needs rosbags)",
    )
    p.add_argument("--frame-id", default="map", help="frame_id of the nav_msgs/Path (default: map)")
    p.add_argument("--vda-version", choices=["2.1.0", "3.0.0"], default="2.1.0", help="VDA 5050 version of the order")
    p.add_argument("--order-id", default=None, help="orderId of the VDA 5050 order (default FROM-TO)")
