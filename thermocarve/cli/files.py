"""Subcommands of the readers: ``info``, ``convert``, ``import-rig``."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..jsonio import dumps
from ..scan import write_frame


def _parse_options(pairs):
    options = {}
    for item in pairs or []:
        if "=" not in item:
            msg = f"--option must look like KEY=VALUE, got {item!r}"
            raise InputError(msg)
        key, value = item.split("=", 1)
        try:
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = value
    return options


def cmd_info(args):
    from ..readers.describe import describe

    options = _parse_options(args.option)
    try:
        info = describe(args.file, **options)
    except TypeError as exc:
        if not options:
            raise
        msg = f"{args.file}: an option its reader does not take ({', '.join(options)}): {exc}"
        raise InputError(msg) from exc
    if args.json:
        print(dumps(info, indent=1))
        return 0
    print(f"{args.file}: {info['format']}, {info['points']} points, {info['cells']} cells")
    if info["time_steps"]:
        ts = info["time_steps"]
        print(f"  {len(ts)} time steps, {ts[0]:g} .. {ts[-1]:g}")
    for name, a in info["arrays"].items():
        rng = a["range"]
        text = "no finite values" if rng is None else f"{rng[0]:.6g} .. {rng[1]:.6g}"
        print(f"  {a['association']:5} {name} ({a['components']} comp.): {text}")
    for key, value in info["metadata"].items():
        if key not in ("radiometric",) and not isinstance(value, (dict, list)):
            print(f"  {key}: {value}")
    for key, value in (info["metadata"].get("radiometric") or {}).items():
        print(f"  {key}: {value:.6g}")
    return 0


def cmd_convert(args):
    from ..readers.thermal_frames import read_thermal

    out = Path(args.output)
    if out.suffix.lower() not in (".tif", ".tiff"):
        msg = f"-o must name a .tiff file, got {out}"
        raise InputError(msg)
    options = {"emissivity": args.emissivity, "reflected": args.reflected, "atmospheric": args.atmospheric, "distance": args.distance,
               "humidity": args.humidity, "window_temperature": args.window_temperature, "window_transmission": args.window_transmission}
    options = {k: v for k, v in options.items() if v is not None}
    options.update(_parse_options(args.option))
    frame = read_thermal(args.frame, **options)
    write_frame(out, frame.temperature, "thermal")
    t = frame.temperature
    print(f"{out}: {t.shape[1]}x{t.shape[0]} float32 °C, {np.nanmin(t):.2f} .. {np.nanmax(t):.2f}")
    return 0


def cmd_import_rig(args):
    from ..readers.rigs import import_rig, import_thermocarve_rig

    views = None
    if args.views:
        views = Path(args.views).read_text().split() if Path(args.views).is_file() else args.views.split(",")
    if args.format == "thermocarve":
        path = import_thermocarve_rig(args.file, args.images, args.output, views=views)
    else:
        path = import_rig(args.format, args.file, args.images, args.output, modality=args.modality, length_unit=args.length_unit, views=views)
    print(f"scan written: {path}")
    return 0


def register(sub):
    p = sub.add_parser("info", help="what a file holds (thermal frame, FEA result, scan)", description="Print what any supported file holds.")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--option", action="append", metavar="KEY=VALUE", help="reader option, e.g. temperature_array=u, temperature_unit=K, step=0")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("convert", help="a thermal frame to a float32 °C TIFF", description="Convert a radiometric frame to float32 °C TIFF, with radiometric overrides.")
    p.add_argument("frame", metavar="FRAME")
    p.add_argument("-o", "--output", required=True, metavar="OUT.tiff")
    p.add_argument("--emissivity", type=float)
    p.add_argument("--reflected", type=float, help="reflected apparent temperature, °C")
    p.add_argument("--atmospheric", type=float, help="atmospheric temperature, °C")
    p.add_argument("--distance", type=float, help="object distance, m")
    p.add_argument("--humidity", type=float, help="relative humidity, 0..1")
    p.add_argument("--window-temperature", type=float, help="IR window temperature, °C")
    p.add_argument("--window-transmission", type=float, help="IR window transmission, 0..1")
    p.add_argument("--option", action="append", metavar="KEY=VALUE", help="other reader options (unit=K, preset=flir-0.04, shape=[240,320] ...)")
    p.set_defaults(func=cmd_convert)

    p = sub.add_parser("import-rig", help="another tool's camera rig to a scan folder", description="Write scan.json (and copy the images) from a rig file.")
    p.add_argument("format", choices=("thermocarve", "middlebury", "pmatrices", "opencv", "colmap", "vgg", "meshroom"),
                   help="thermocarve: a rig.json of calibrate-turntable with the frames taken on it (thermal, times from capture.jsonl or FLIR files)")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--images", required=True, metavar="DIR")
    p.add_argument("-o", "--output", required=True, metavar="SCAN_DIR")
    p.add_argument("--modality", choices=("visual", "thermal"), default="visual", help="thermal frames are converted to float32 °C TIFF")
    p.add_argument("--length-unit", choices=("mm", "m", "cm", "in"), default=None, help="the unit of the rig's translations")
    p.add_argument("--views", default=None, help="only these images: a comma list or a file of names")
    p.set_defaults(func=cmd_import_rig)
