#!/usr/bin/env python3
"""photo_check.py — checks of vsi_scene's photographs (8-bit grey PNGs),
with a small PNG decoder (the standard library's zlib only).

  photo_check.py same A.png B.png
      the same size and pixels within 1 grey level (a different zlib may
      encode the same pixels differently, a different libm shade a pixel
      one level apart)
  photo_check.py highlights IMAGES MASKS HIGHLIGHTS.txt
      for a flash-lit set: every highlight's pixel is saturated (255) in its
      image and inside (255) in its mask, every saturated pixel lies within
      5 pixels of one of its image's highlights (no highlight that the
      file lacks), and every image's border is background in its mask
Exit status 1 when a check fails, with a message.
"""
import os
import struct
import sys
import zlib


def read_grey(path):
    """(width, height, rows) of an 8-bit grey, non-interlaced PNG."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(path + ": not a PNG")
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour != 0 or interlace != 0:
                raise ValueError(path + ": not 8-bit grey, non-interlaced")
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    rows, prev = [], bytearray(w)
    for y in range(h):
        f = raw[y * (w + 1)]
        r = bytearray(raw[y * (w + 1) + 1:(y + 1) * (w + 1)])
        for x in range(w):
            a = r[x - 1] if x else 0
            b = prev[x]
            c = prev[x - 1] if x else 0
            if f == 1:
                r[x] = (r[x] + a) & 255
            elif f == 2:
                r[x] = (r[x] + b) & 255
            elif f == 3:
                r[x] = (r[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                r[x] = (r[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(r)
        prev = r
    return w, h, rows


def same(a, b):
    wa, ha, ra = read_grey(a)
    wb, hb, rb = read_grey(b)
    if (wa, ha) != (wb, hb):
        return "%s: %dx%d, %s: %dx%d" % (a, wa, ha, b, wb, hb)
    worst = max(abs(p - q) for x, y in zip(ra, rb) for p, q in zip(x, y))
    return None if worst <= 1 else "%s and %s: pixels differ by up to %d levels" % (a, b, worst)


def highlights(images, masks, path):
    spots = {}
    for line in open(path):
        f = line.split("#")[0].split()
        if not f:
            continue
        if len(f) != 3:
            return "%s: a line with a light (%s): this check is for flash-lit sets" % (path, line.strip())
        spots.setdefault(f[0], []).append((float(f[1]), float(f[2])))
    names = sorted(os.listdir(images))
    count = 0
    for name in names:
        w, h, img = read_grey(os.path.join(images, name))
        _, _, mask = read_grey(os.path.join(masks, name))
        mine = spots.get(name, [])
        for u, v in mine:
            i, j = int(u), int(v)  # the pixel whose area holds (u, v)
            if img[j][i] != 255 or mask[j][i] != 255:
                return "%s: highlight (%g, %g): image %d, mask %d, not 255" % (name, u, v, img[j][i], mask[j][i])
            count += 1
        for j in range(h):
            for i in range(w):
                if img[j][i] >= 250 and not any((i + 0.5 - u) ** 2 + (j + 0.5 - v) ** 2 <= 25 for u, v in mine):
                    return "%s: a saturated pixel (%d, %d) far from every highlight" % (name, i, j)
        if any(mask[0]) or any(mask[-1]) or any(r[0] or r[-1] for r in mask):
            return "%s: the mask touches the image's border" % name
    unknown = set(spots) - set(names)
    if unknown:
        return "%s: highlights of images not in %s: %s" % (path, images, " ".join(sorted(unknown)))
    print("%d images: every one of %d highlights saturated and inside its mask, no other" % (len(names), count))
    return None


def contours(masks, model, scene):
    cam = [l.split() for l in open(os.path.join(model, "cameras.txt")) if l.strip() and l[0] != "#"][0]
    if cam[1] != "PINHOLE":
        return "contours: a PINHOLE camera only, not " + cam[1]
    fx, fy, cx, cy = map(float, cam[4:8])
    rows = [l.split() for l in open(os.path.join(model, "images.txt")) if l[0] != "#"]
    views = {}
    for r in rows[0::2]:
        w, x, y, z = map(float, r[1:5])
        R = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
             [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
             [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        views[int(r[0]) - 1] = (R, r[9])
    worst, count = 0.0, 0
    for line in open(scene):
        if not line.startswith("contour"):
            continue
        f = line.split("#")[0].split()
        d = list(map(float, f[4:7]))
        k = int(line.split("# camera ")[1].split(":")[0])
        R, name = views[k]
        p = [sum(R[a][b] * d[b] for b in range(3)) for a in range(3)]
        u, v = fx * p[0] / p[2] + cx, fy * p[1] / p[2] + cy
        w, h, m = read_grey(os.path.join(masks, name))
        x, y = u - 0.5, v - 0.5  # pixel centres at i + 0.5
        i, j = int(x), int(y)
        a, b = x - i, y - j
        val = ((1 - a) * (1 - b) * m[j][i] + a * (1 - b) * m[j][i + 1] + (1 - a) * b * m[j + 1][i] +
               a * b * m[j + 1][i + 1]) / 255.0
        worst = max(worst, abs(val - 0.5))
        count += 1
    if count == 0:
        return scene + ": no contour record"
    if worst > 0.2:
        return "contours: a mask reads %.3f at its silhouette, not 0.5 within 0.2" % (0.5 + worst)
    print("%d contour rays on the masks' silhouettes: coverage 0.5 within %.3f" % (count, worst))
    return None


def main(argv):
    if len(argv) == 4 and argv[1] == "same":
        err = same(argv[2], argv[3])
    elif len(argv) == 5 and argv[1] == "highlights":
        err = highlights(argv[2], argv[3], argv[4])
    elif len(argv) == 5 and argv[1] == "contours":
        err = contours(argv[2], argv[3], argv[4])
    else:
        print(__doc__, file=sys.stderr)
        return 2
    if err:
        print("photo_check: " + err, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
