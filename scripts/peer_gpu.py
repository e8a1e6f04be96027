#!/usr/bin/env python3
"""The GPU peer benchmark (issue 5): Voxcast's CUDA renderer against VTK's GPU ray caster on the
same card, the same volume, transfer functions and cameras, each against its own converged render.

  peer_gpu.py nrrd-raw IN.nrrd OUT.raw
      Writes the voxels of a NRRD (as `voxcast convert` writes it: attached, gzip or raw) as raw
      little-endian scalars, x fastest, for vtk_gpu_bench.py --volume, and prints one line:
      "W H D SX SY SZ DTYPE" (spacing in mm: the lengths of the space directions).
  peer_gpu.py summary --vtk-dir DIR --ours OURS.json [--ours OURS2.json …] --out SUMMARY.json [--plot OUT.png]
      Reads VTK's runs (DIR/vtk_<scene>_<tag>.json and the PNG montage each names; the run tagged
      `conv` is the scene's converged reference) and our `voxcast bench --camera-json` JSON(s)
      (one per sampler; OURS.png beside OURS.json, if there, is our montage for a camera check),
      and writes the summary: per scene VTK's (sampleDistance, medianMs, rmse8), ours (variant,
      totalMedianMs, rmse8), and the peer ratio at equal or lower error.
  peer_gpu.py plot SUMMARY.json OUT.png
      Run time against error, both renderers, one panel per scene.

VTK's error is the RMSE of its 8-bit RGB montage (values /255) against the montage of its converged
run, over the views' tiles; ours is `rmse8` from our bench (the same measure against our own
converged render). The peer ratio for a VTK setting is VTK's median frame time divided by our
fastest `totalMedianMs` among our variants whose rmse8 ≤ VTK's rmse8 at that setting.

nrrd-raw and summary need only numpy (they run on the GPU machine too); plot needs matplotlib.
"""
import argparse
import glob
import json
import math
import os
import re
import struct
import sys
import zlib

import numpy as np

NRRD_TYPES = {  # NRRD type names -> (numpy little-endian dtype, vtk_gpu_bench.py --dtype)
    **dict.fromkeys(["short", "short int", "signed short", "signed short int", "int16", "int16_t"], ("<i2", "int16")),
    **dict.fromkeys(["ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"], ("<u2", "uint16")),
    **dict.fromkeys(["uchar", "unsigned char", "uint8", "uint8_t"], ("u1", "uint8")),
    "float": ("<f4", "float32"),
}
TARGET_RATIO = 20.0  # issue 5: >= 20x faster than VTK at equal or lower error


# ---------------------------------------------------------------------------------------------- NRRD
def nrrd_header(path):
    """(fields, byte offset of the data) of an attached-data NRRD."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    if not head.startswith(b"NRRD000"):
        raise ValueError(f"{path}: not a NRRD file")
    end = head.find(b"\n\n")
    if end < 0:
        raise ValueError(f"{path}: no end of header in the first 64 KiB")
    fields = {}
    for line in head[:end].decode("latin-1").splitlines()[1:]:
        if line.startswith("#") or not line.strip():
            continue
        key, sep, value = line.partition(": ")
        if not sep:  # key/value pairs use ":=", and are ignored
            continue
        fields[key.strip().lower()] = value.strip()
    return fields, end + 2


def nrrd_to_raw(src, dst):
    """Copies the voxels of NRRD src into raw dst (little-endian, x fastest); returns dims, spacing, dtype."""
    fields, offset = nrrd_header(src)
    if "data file" in fields or "datafile" in fields:
        raise ValueError(f"{src}: detached data files are not supported")
    if int(fields.get("dimension", 0)) != 3:
        raise ValueError(f"{src}: needs a 3-D volume, not dimension {fields.get('dimension')}")
    dims = [int(t) for t in fields["sizes"].split()]
    if fields.get("type", "").lower() not in NRRD_TYPES:
        raise ValueError(f"{src}: voxel type {fields.get('type')!r} is not one of {sorted(set(v[1] for v in NRRD_TYPES.values()))}")
    np_dtype, bench_dtype = NRRD_TYPES[fields["type"].lower()]
    if int(fields.get("byte skip", 0)) or int(fields.get("line skip", 0)):
        raise ValueError(f"{src}: byte skip / line skip are not supported")
    if "space directions" in fields:
        vecs = re.findall(r"\(([^)]*)\)", fields["space directions"])
        if len(vecs) != 3:
            raise ValueError(f"{src}: expected 3 space directions, got {fields['space directions']!r}")
        spacing = [math.sqrt(sum(float(t) ** 2 for t in v.split(","))) for v in vecs]
    elif "spacings" in fields:
        spacing = [float(t) for t in fields["spacings"].split()]
    else:
        spacing = [1.0, 1.0, 1.0]
    big = fields.get("endian", "little").lower() == "big" and np.dtype(np_dtype).itemsize > 1
    encoding = fields.get("encoding", "raw").lower()
    if encoding in ("gzip", "gz"):
        dec = zlib.decompressobj(wbits=47)  # gzip or zlib header
    elif encoding == "raw":
        dec = None
    else:
        raise ValueError(f"{src}: encoding {encoding!r} is not supported (raw, gzip)")
    need = dims[0] * dims[1] * dims[2] * np.dtype(np_dtype).itemsize
    done = 0
    carry = b""
    itemsize = np.dtype(np_dtype).itemsize
    with open(src, "rb") as f, open(dst, "wb") as out:
        f.seek(offset)
        while done < need:
            chunk = f.read(8 << 20)
            if not chunk:
                break
            data = dec.decompress(chunk) if dec else chunk
            data = carry + data
            usable = min(len(data) - len(data) % itemsize, need - done)
            block, carry = data[:usable], data[usable:]
            if big:
                block = np.frombuffer(block, np_dtype.replace("<", ">")).astype(np_dtype).tobytes()
            out.write(block)
            done += len(block)
    if done != need:
        raise ValueError(f"{src}: holds {done} bytes of voxels, sizes {dims} need {need}")
    return dims, spacing, bench_dtype


# ---------------------------------------------------------------------------------------------- PNG
def _unfilter_row(ftype, row, prev, bpp):
    if ftype == 0:
        return row
    if ftype == 2:
        return (row + prev).astype(np.uint8)
    if ftype == 1:  # Sub: a running sum per channel
        r = row.reshape(-1, bpp).astype(np.int64)
        return (np.cumsum(r, axis=0) & 0xFF).astype(np.uint8).reshape(-1)
    # Average and Paeth depend on the reconstructed left byte: plain Python over the row.
    out = bytearray(row.tobytes())
    up = prev.tobytes()
    n = len(out)
    if ftype == 3:
        for i in range(n):
            left = out[i - bpp] if i >= bpp else 0
            out[i] = (out[i] + ((left + up[i]) >> 1)) & 0xFF
    elif ftype == 4:
        for i in range(n):
            if i >= bpp:
                a, c = out[i - bpp], up[i - bpp]
            else:
                a = c = 0
            b = up[i]
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            out[i] = (out[i] + (a if pa <= pb and pa <= pc else (b if pb <= pc else c))) & 0xFF
    else:
        raise ValueError(f"PNG filter type {ftype}")
    return np.frombuffer(bytes(out), np.uint8)


def _read_png_numpy(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, hdr = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    w, h, depth, ctype, _, _, interlace = hdr
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if depth != 8 or channels is None or interlace:
        raise ValueError(f"{path}: only 8-bit, non-interlaced grey/RGB/RGBA PNGs are read here")
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8)
    stride = w * channels
    raw = raw[:h * (stride + 1)].reshape(h, stride + 1)
    img = np.empty((h, stride), np.uint8)
    prev = np.zeros(stride, np.uint8)
    for y in range(h):
        prev = img[y] = _unfilter_row(int(raw[y, 0]), raw[y, 1:], prev, channels)
    img = img.reshape(h, w, channels)
    if channels < 3:
        img = np.repeat(img[:, :, :1], 3, axis=2)
    return img[:, :, :3]


def read_png_rgb(path):
    """8-bit RGB image (rows top first) as uint8 [h, w, 3]: Pillow if present, else plain numpy."""
    try:
        from PIL import Image
    except ImportError:
        return _read_png_numpy(path)
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def tiles(img, cols, tile_w, tile_h, count):
    """The first `count` tiles of a montage (view k at row k // cols, column k % cols, from the top left)."""
    return [img[(k // cols) * tile_h:(k // cols + 1) * tile_h, (k % cols) * tile_w:(k % cols + 1) * tile_w]
            for k in range(count)]


def rmse8(a_tiles, b_tiles):
    """RMSE of 8-bit RGB values in [0, 1] over all tiles (each tile weighted by its pixels)."""
    sq = n = 0.0
    for a, b in zip(a_tiles, b_tiles):
        d = a.astype(np.float64) / 255.0 - b.astype(np.float64) / 255.0
        sq += float(np.sum(d * d))
        n += d.size
    return math.sqrt(sq / n)


def silhouette_iou(a_tiles, b_tiles, level=2):
    """Overlap of the pixels that are not black (any channel > level) in both: 1 where the volume
    lands on the same pixels, far less where the cameras or the image orientation disagree."""
    inter = union = 0
    for a, b in zip(a_tiles, b_tiles):
        ma, mb = a.max(axis=2) > level, b.max(axis=2) > level
        inter += int(np.sum(ma & mb))
        union += int(np.sum(ma | mb))
    return inter / union if union else 1.0


# ---------------------------------------------------------------------------------------------- summary
def scene_name(path):
    return os.path.splitext(os.path.basename(path))[0].lower()


def load_vtk_runs(vtk_dir):
    """{scene: {tag: (json, montage tiles)}} from DIR/vtk_<scene>_<tag>.json."""
    runs = {}
    for f in sorted(glob.glob(os.path.join(vtk_dir, "vtk_*_*.json"))):
        m = re.fullmatch(r"vtk_(.+)_([^_]+)\.json", os.path.basename(f))
        if not m:
            continue
        with open(f) as fh:
            d = json.load(fh)
        if "medianMs" not in d or "montage" not in d:
            print(f"peer_gpu: {f}: no timings or no montage; skipped", file=sys.stderr)
            continue
        mt = d["montage"]
        png = os.path.join(os.path.dirname(f), mt["file"])
        try:
            img = read_png_rgb(png)
        except (OSError, ValueError) as e:
            print(f"peer_gpu: {png}: {e}; run skipped", file=sys.stderr)
            continue
        ts = tiles(img, mt["cols"], mt["tile"][0], mt["tile"][1], len(d["cameras"]))
        runs.setdefault(m.group(1), {})[m.group(2)] = (d, ts)
    return runs


def same_cameras(a, b, tol=1e-6):
    if len(a) != len(b):
        return False
    for ca, cb in zip(a, b):
        for key in ("position", "focalPoint", "viewUp"):
            if max(abs(x - y) for x, y in zip(ca[key], cb[key])) > tol * max(1.0, max(map(abs, ca[key]))):
                return False
        if abs(ca["viewAngle"] - cb["viewAngle"]) > 1e-9:
            return False
    return True


def load_ours(paths):
    """{scene: [variant rows]} and the run details from our bench JSON(s), one per sampler."""
    scenes, info = {}, []
    for p in paths:
        with open(p) as f:
            d = json.load(f)
        peer = d.get("peer")
        if not peer:
            raise ValueError(f"{p}: no 'peer' object (was it `voxcast bench --backend cuda --camera-json …`?)")
        sampler = peer.get("sampler", d.get("sampler", "?"))
        png = os.path.splitext(p)[0] + ".png"
        info.append({"file": os.path.basename(p), "sampler": sampler, "machine": d.get("machine", {}),
                     "date": d.get("date"), "volume": d.get("volume"), "cameras": peer.get("cameras"),
                     "size": peer.get("size"), "skipScheme": peer.get("skipScheme"), "gradient": peer.get("gradient"),
                     "montage": dict(peer.get("montage", {}), png=os.path.basename(png) if os.path.exists(png) else None),
                     "_png": png if os.path.exists(png) else None})
        for s in peer["scenes"]:
            name = scene_name(s["tf"])
            for v in s["variants"]:
                label = f"{sampler} Δ{v['step']:g} {'pre-integrated' if v['preintegrate'] else 'plain'}"
                if "readBack" in v:  # read-back choices measured side by side (fourteenth session on)
                    label += f" {v['readBack']}"
                scenes.setdefault(name, []).append(dict(v, sampler=sampler, variant=label, shade=s.get("shade")))
    return scenes, info


def summarize(vtk_dir, ours_paths, ref_tag="conv"):
    runs = load_vtk_runs(vtk_dir)
    ours, ours_info = load_ours(ours_paths)
    out_scenes = []
    vtk_meta = None
    for name in sorted(set(runs) | set(ours), key=lambda n: (list(ours).index(n) if n in ours else 99, n)):
        s = {"name": name}
        vr = runs.get(name, {})
        ref = vr.get(ref_tag)
        rows = []
        if ref is None:
            s["vtkNote"] = f"no converged VTK run (tag '{ref_tag}')" if vr else "no VTK runs"
        else:
            ref_json, ref_tiles = ref
            vtk_meta = vtk_meta or ref_json
            s["vtkReference"] = {"tag": ref_tag, "sampleDistance": ref_json["settings"]["sampleDistance"],
                                 "medianMs": ref_json["medianMs"], "frames": ref_json["frames"]}
            s["camerasIdentical"] = all(same_cameras(d["cameras"], ref_json["cameras"]) for d, _ in vr.values())
            for tag, (d, ts) in vr.items():
                if tag == ref_tag:
                    continue
                rows.append({"tag": tag, "sampleDistance": d["settings"]["sampleDistance"], "medianMs": d["medianMs"],
                             "p95Ms": d["p95Ms"], "frames": d["frames"], "firstRenderMs": d.get("firstRenderMs"),
                             "rmse8": rmse8(ts, ref_tiles), "softwareRenderer": d.get("softwareRenderer")})
            rows.sort(key=lambda r: -r["sampleDistance"])
        s["vtk"] = rows
        mine = sorted(ours.get(name, []), key=lambda v: (v["sampler"], v["preintegrate"], -v["step"]))
        s["ours"] = [{k: v[k] for k in ("variant", "sampler", "step", "preintegrate", "totalMedianMs", "totalP95Ms",
                                        "kernelMedianMs", "rmse8") if k in v} for v in mine]
        ratios = []
        for r in rows:
            ok = [v for v in mine if v["rmse8"] <= r["rmse8"]]
            best = min(ok, key=lambda v: v["totalMedianMs"]) if ok else None
            ratios.append({"vtkTag": r["tag"], "vtkSampleDistance": r["sampleDistance"], "vtkMedianMs": r["medianMs"],
                           "vtkRmse8": r["rmse8"], "oursVariant": best and best["variant"],
                           "oursTotalMedianMs": best and best["totalMedianMs"], "oursRmse8": best and best["rmse8"],
                           "ratio": best and r["medianMs"] / best["totalMedianMs"],
                           "note": None if best else "none of our variants is this accurate"})
        s["peerRatio"] = ratios
        got = [x["ratio"] for x in ratios if x["ratio"] is not None]
        s["minRatio"] = min(got) if got else None
        s["meetsTarget"] = bool(got) and len(got) == len(ratios) and min(got) >= TARGET_RATIO
        out_scenes.append(s)

    # Camera check: our montage against VTK's converged montage of the same scene (not an error figure:
    # the two shade differently; the silhouette overlap says whether they see the same thing).
    checks = []
    for oi in ours_info:
        png, mt = oi.pop("_png"), oi["montage"]
        name = scene_name(mt.get("tf", "")) if mt.get("tf") else None
        if png and name in runs and ref_tag in runs[name]:
            ref_json, ref_tiles = runs[name][ref_tag]
            img = read_png_rgb(png)
            h_img, w_img, _ = img.shape
            cols, rows_ = mt.get("cols", 1), mt.get("rows", 1)
            ts = tiles(img, cols, w_img // cols, h_img // rows_, len(ref_tiles))
            if ts[0].shape == ref_tiles[0].shape:
                checks.append({"ours": os.path.basename(png), "scene": name, "oursStep": mt.get("step"),
                               "against": f"VTK {ref_tag}", "rmse8": rmse8(ts, ref_tiles),
                               "silhouetteIoU": silhouette_iou(ts, ref_tiles)})
    vm = vtk_meta or {}
    return {"schema": "voxcast.gpu-peer/1",
            "target": f"ours >= {TARGET_RATIO:g}x faster than VTK at equal or lower error, each against its own converged render",
            "timing": {"vtk": vm.get("timing", "wall clock of Render() + WaitForCompletion() per frame"),
                       "ours": "totalMedianMs: request to image in host memory, wall clock"},
            "vtk": {"version": vm.get("vtkVersion"), "renderWindow": vm.get("renderWindow"), "gl": vm.get("gl"),
                    "softwareRenderer": vm.get("softwareRenderer"), "volume": vm.get("volume"),
                    "settings": vm.get("settings")},
            "ours": ours_info, "cameraCheck": checks, "scenes": out_scenes}


def print_summary(sm, file=sys.stdout):
    for s in sm["scenes"]:
        print(f"== {s['name']}: VTK converged {s.get('vtkReference', {}).get('sampleDistance', '—')} mm"
              f"{'' if s.get('camerasIdentical', True) else '  (WARNING: VTK runs saw different cameras)'}"
              f"{'  ' + s['vtkNote'] if 'vtkNote' in s else ''}", file=file)
        for r in s["peerRatio"]:
            ours = (f"ours {r['oursVariant']}: {r['oursTotalMedianMs']:.3f} ms, rmse8 {r['oursRmse8']:.5f} -> "
                    f"{r['ratio']:.1f}x" if r["ratio"] is not None else r["note"])
            print(f"  VTK {r['vtkSampleDistance']:.4g} mm: {r['vtkMedianMs']:.2f} ms, rmse8 {r['vtkRmse8']:.5f} | {ours}",
                  file=file)
        if s["minRatio"] is not None:
            print(f"  min ratio {s['minRatio']:.1f}x ({'meets' if s['meetsTarget'] else 'misses'} the "
                  f"{TARGET_RATIO:g}x target)", file=file)
    for c in sm["cameraCheck"]:
        print(f"camera check: {c['ours']} vs {c['against']} of {c['scene']}: silhouette IoU {c['silhouetteIoU']:.3f}, "
              f"rmse8 {c['rmse8']:.4f}", file=file)


# ---------------------------------------------------------------------------------------------- plot
def plot(sm, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = [s for s in sm["scenes"] if s["vtk"] or s["ours"]]
    fig, axes = plt.subplots(1, max(1, len(scenes)), figsize=(4.6 * max(1, len(scenes)), 4.2), squeeze=False)
    floor = 1e-5  # log axes: an exact match is drawn at this error
    for ax, s in zip(axes[0], scenes):
        groups = {}
        for v in s["ours"]:
            groups.setdefault((v["sampler"], v["preintegrate"]), []).append(v)
        for (sampler, pre), rows in sorted(groups.items()):
            rows = sorted(rows, key=lambda r: r["step"])
            ax.plot([r["totalMedianMs"] for r in rows], [max(r["rmse8"], floor) for r in rows], "o-",
                    label=f"Voxcast CUDA {sampler}" + (" pre-integrated" if pre else ""))
            for r in rows if pre else []:  # the plain curves lie close: label the pre-integrated ones
                ax.annotate(f"Δ{r['step']:g}", (r["totalMedianMs"], max(r["rmse8"], floor)), fontsize=6,
                            textcoords="offset points", xytext=(3, 3))
        rows = sorted(s["vtk"], key=lambda r: -r["sampleDistance"])
        if rows:
            t = [r["medianMs"] for r in rows]
            e = [max(r["rmse8"], floor) for r in rows]
            ax.plot(t, e, "s--", color="k", label=f"VTK {sm['vtk'].get('version') or ''} GPU mapper")
            ax.plot([x / TARGET_RATIO for x in t], e, ":", color="0.6", label=f"VTK ÷ {TARGET_RATIO:g} (target)")
            for r, x, y in zip(rows, t, e):
                ax.annotate(f"{r['sampleDistance']:.3g} mm", (x, y), fontsize=6, textcoords="offset points",
                            xytext=(3, -9))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("frame time, ms (median, wall clock)")
        ax.set_ylabel("RMSE (8-bit) against own converged render")
        title = s["name"]
        if s.get("minRatio") is not None:
            title += f" (min ratio {s['minRatio']:.1f}×)"
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    o = sm["ours"][0] if sm["ours"] else {}
    gpu = (o.get("machine") or {}).get("gpu", "?")
    vol = (sm["vtk"].get("volume") or {}).get("dims") or (o.get("volume") or {}).get("dims")
    size = o.get("size") or (sm["vtk"].get("settings") or {}).get("size")
    fig.suptitle(f"GPU peer benchmark, {size[0] if size else '?'}², {gpu}, VTK {sm['vtk'].get('version')} "
                 f"via {sm['vtk'].get('renderWindow')}, volume {vol}")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("nrrd-raw")
    p.add_argument("nrrd")
    p.add_argument("raw")
    p = sub.add_parser("summary")
    p.add_argument("--vtk-dir", required=True)
    p.add_argument("--ours", action="append", default=[], required=True, help="our bench JSON; repeat per sampler")
    p.add_argument("--ref-tag", default="conv", help="tag of VTK's converged run (default conv)")
    p.add_argument("--out", required=True)
    p.add_argument("--plot", help="also plot (needs matplotlib)")
    p = sub.add_parser("plot")
    p.add_argument("summary")
    p.add_argument("png")
    a = ap.parse_args()
    try:
        if a.cmd == "nrrd-raw":
            dims, spacing, dtype = nrrd_to_raw(a.nrrd, a.raw)
            print(*dims, *(repr(s) for s in spacing), dtype)
        elif a.cmd == "summary":
            sm = summarize(a.vtk_dir, a.ours, a.ref_tag)
            with open(a.out, "w") as f:
                json.dump(sm, f, indent=1)
            print_summary(sm)
            if a.plot:
                plot(sm, a.plot)
        else:
            with open(a.summary) as f:
                plot(json.load(f), a.png)
    except (OSError, ValueError, KeyError) as e:
        sys.exit(f"peer_gpu: {type(e).__name__}: {e}")


if __name__ == "__main__":
    main()
