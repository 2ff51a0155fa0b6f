"""``alignav bag`` and ``alignav dataset``: recordings and the STERLING datasets cut from them."""

from __future__ import annotations

import argparse


def bag_info(args: argparse.Namespace) -> int:
    from alignav.store.bags import topic_summary
    for topic, e in topic_summary(args.bag).items():
        print(f"{topic:32s} {e['type']:36s} {e['count']:7d} msgs  {e['rate_hz']:8.2f} Hz")
    return 0


def dataset_build(args: argparse.Namespace) -> int:
    from alignav.store.datasets import build_dataset
    from alignav.store.profiles import load_profile
    manifest = build_dataset(args.bags, load_profile(args.profile), args.out, progress=not args.quiet,
                             overwrite=args.overwrite)
    c = manifest["counts"]
    print(f"{args.out}: {c['samples']} samples, {c['views']} views (mean {c['mean_views']:.1f}), "
          f"tags: {', '.join(manifest['tags']) or 'none'}")
    return 0


def dataset_show(args: argparse.Namespace) -> int:
    from alignav.bench.plots import draw_view_grid
    from alignav.store.datasets import open_dataset
    ds = open_dataset(args.dataset)
    c = ds.manifest["counts"]
    print(f"{ds.root}: {c['samples']} samples, {c['views']} views (mean {c['mean_views']:.1f}, "
          f"min {c['min_views']}, max {c['max_views']}); ipt {tuple(ds.ipt.shape)}; tags {ds.manifest['tags']}")
    if args.out:
        draw_view_grid(ds, args.out)
        print(args.out)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    bag = sub.add_parser("bag", help="inspect recordings").add_subparsers(dest="bag_command", required=True)
    bi = bag.add_parser("info", help="topics, types, counts and rates of a ROS 1 .bag or ROS 2 bag")
    bi.add_argument("bag", help="a ROS 1 .bag file, a ROS 2 .mcap file or a ROS 2 bag directory")
    bi.set_defaults(func=bag_info)

    ds = sub.add_parser("dataset", help="STERLING datasets").add_subparsers(dest="dataset_command", required=True)
    b = ds.add_parser("build", help="cut multi-view patches and IPT spectra from bags into a dataset folder")
    b.add_argument("bags", nargs="+", help="ROS 1 .bag files, ROS 2 .mcap files or ROS 2 bag directories")
    b.add_argument("--profile", required=True, help="robot profile: built-in name (husky-sim) or YAML path")
    b.add_argument("--out", required=True, help="dataset folder to create")
    b.add_argument("--overwrite", action="store_true", help="replace an existing dataset folder")
    b.add_argument("--quiet", action="store_true", help="no progress bars")
    b.set_defaults(func=dataset_build)
    sh = ds.add_parser("show", help="print a dataset's counts; with --out, draw a grid of its multi-view patches")
    sh.add_argument("dataset", help="dataset folder (alignav dataset build)")
    sh.add_argument("--out", help="PNG path for the patch grid")
    sh.set_defaults(func=dataset_show)
