"""Generate the textured household props of [004 Fig. 9] (and distractors).

Run ``python models_mjcf/props/generate_props.py`` from the repository root to
rewrite, deterministically, for every prop in :data:`PROPS`:

- ``<name>/<name>.png``  texture atlas printed like packaging (colour fields,
  stripes, lettering, a logo, small print, a barcode);
- ``<name>/<name>.obj``  visual mesh with texture coordinates into the atlas;
- ``<name>/prop.xml``    MJCF: the visual mesh (group 2, no collision) and a
  collision primitive of the same size carrying the prop's mass;
- ``catalog.json``       the catalogue ``envs.props`` reads (shape, size, mass,
  dominant colour, symmetry, role).

Object frame of every prop: origin at the centre of its bounding box, z up
(the axis of a can), x along a box's width, y along its depth; a box's
"front" face has normal -y. Units: metres, kilograms. Texture resolution is
:data:`PX_PER_M` pixels per metre of surface.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
PX_PER_M = 2000.0
CYLINDER_SEGMENTS = 64

# Full dimensions: box (width x, depth y, height z); cylinder (radius, height).
PROPS: dict[str, dict] = {
    "rice_package": dict(
        shape="box",
        size=(0.12, 0.055, 0.18),
        mass=0.5,
        role="target",
        colors=[(205, 32, 38), (250, 236, 200), (30, 30, 30), (240, 190, 40)],
        title="RICE",
        subtitle="LONG GRAIN",
        seed=1,
    ),
    "raisin_box": dict(
        shape="box",
        size=(0.09, 0.04, 0.13),
        mass=0.25,
        role="target",
        colors=[(80, 40, 150), (250, 250, 250), (250, 210, 40), (30, 20, 60)],
        title="RAISINS",
        subtitle="SUN DRIED",
        seed=2,
    ),
    "cleaner_bottle": dict(
        shape="box",
        size=(0.09, 0.055, 0.24),
        mass=0.55,
        role="target",
        colors=[(235, 225, 40), (20, 120, 200), (255, 255, 255), (20, 20, 20)],
        title="CLEANER",
        subtitle="MULTI SURFACE",
        seed=3,
    ),
    "soda_can": dict(
        shape="cylinder",
        size=(0.033, 0.122),
        mass=0.36,
        role="target",
        colors=[(20, 150, 60), (250, 250, 250), (240, 220, 30), (10, 60, 30)],
        title="SODA",
        subtitle="LEMON LIME",
        seed=4,
    ),
    "cup": dict(
        shape="cylinder",
        size=(0.04, 0.095),
        mass=0.28,
        role="target",
        colors=[(245, 245, 240), (30, 80, 180), (200, 60, 40), (60, 60, 60)],
        title="CUP",
        subtitle="MORNING",
        seed=5,
    ),
    "soup_can": dict(
        shape="cylinder",
        size=(0.0335, 0.10),
        mass=0.35,
        role="target",
        colors=[(235, 120, 30), (255, 250, 235), (120, 30, 20), (40, 140, 60)],
        title="SOUP",
        subtitle="TOMATO",
        seed=6,
    ),
    "fruit_can": dict(
        shape="cylinder",
        size=(0.0425, 0.112),
        mass=0.48,
        role="target",
        colors=[(250, 200, 30), (200, 30, 120), (40, 150, 40), (255, 255, 255)],
        title="FRUIT",
        subtitle="IN SYRUP",
        seed=7,
    ),
    # Same dominant colour as the rice package: the distractor of [004 §4.5].
    "pasta_box": dict(
        shape="box",
        size=(0.10, 0.045, 0.20),
        mass=0.4,
        role="distractor",
        colors=[(205, 32, 38), (255, 255, 255), (20, 60, 150), (250, 250, 250)],
        title="PASTA",
        subtitle="PENNE",
        seed=8,
    ),
}


# ----------------------------------------------------------------- textures
def _put_text_fit(
    img: np.ndarray, text: str, box: tuple[int, int, int, int], color, thickness_scale: float = 0.08
) -> None:
    """Draw ``text`` as large as fits in box=(x, y, w, h) (pixels)."""
    x, y, w, h = box
    font = cv2.FONT_HERSHEY_DUPLEX
    (tw, th), _ = cv2.getTextSize(text, font, 1.0, 1)
    scale = max(0.2, min(w / tw, h / th) * 0.9)
    thick = max(1, int(round(scale * 30 * thickness_scale)))
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    org = (x + (w - tw) // 2, y + (h + th) // 2)
    cv2.putText(img, text, org, font, scale, color, thick, cv2.LINE_AA)


def _small_print(img: np.ndarray, box, color, rng: np.random.Generator) -> None:
    """Lines of small random lettering, like ingredients lists."""
    x, y, w, h = box
    letters = "ABCDEFGHIKLMNOPRSTUVW0123456789 "
    line_h = 14
    for row in range(y + line_h, y + h, line_h + 4):
        n = max(3, w // 9)
        s = "".join(rng.choice(list(letters), size=n))
        cv2.putText(img, s, (x, row), cv2.FONT_HERSHEY_PLAIN, 0.9, color, 1, cv2.LINE_AA)


def _logo(img: np.ndarray, centre, radius: int, c_out, c_in) -> None:
    cx, cy = centre
    cv2.circle(img, (cx, cy), radius, c_out, -1, cv2.LINE_AA)
    cv2.circle(img, (cx, cy), int(radius * 0.8), c_in, max(2, radius // 8), cv2.LINE_AA)
    pts = []
    for k in range(10):  # a five-pointed star
        r = radius * (0.6 if k % 2 == 0 else 0.25)
        a = -math.pi / 2 + k * math.pi / 5
        pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    cv2.fillPoly(img, [np.round(pts).astype(np.int32)], c_in, cv2.LINE_AA)


def _barcode(img: np.ndarray, box, rng: np.random.Generator) -> None:
    x, y, w, h = box
    cv2.rectangle(img, (x, y), (x + w, y + h), (255, 255, 255), -1)
    u = x + 3
    while u < x + w - 3:
        bw = int(rng.integers(1, 4))
        if rng.random() < 0.55:
            cv2.rectangle(img, (u, y + 3), (u + bw - 1, y + h - 3), (0, 0, 0), -1)
        u += bw


def design_panel(w: int, h: int, spec: dict, rng: np.random.Generator, variant: str) -> np.ndarray:
    """One printed panel (H x W x 3 RGB uint8) in the prop's palette.

    variant: ``main`` (title, logo, stripes), ``side`` (small print, band),
    ``back`` (small print, barcode), ``lid`` (plain band and small logo).
    """
    c0, c1, c2, c3 = (tuple(int(v) for v in c) for c in spec["colors"])
    img = np.empty((h, w, 3), np.uint8)
    img[:] = c0
    # Subtle print grain so that even the colour fields are not flat.
    grain = rng.normal(0.0, 6.0, size=(h, w, 1))
    img = np.clip(img.astype(np.float32) + grain, 0, 255).astype(np.uint8)
    if variant == "main":
        # Diagonal stripes in the lower third, a light title band, a logo.
        band_y0, band_y1 = int(0.30 * h), int(0.55 * h)
        stripes = img[int(0.72 * h) :].copy()
        period = max(8, w // 9)
        yy, xx = np.mgrid[0 : stripes.shape[0], 0:w]
        mask = ((xx + yy) // (period // 2)) % 2 == 0
        stripes[mask] = c3
        img[int(0.72 * h) :] = stripes
        img[band_y0:band_y1] = c1
        _put_text_fit(
            img, spec["title"], (int(0.04 * w), band_y0, int(0.92 * w), band_y1 - band_y0), c2
        )
        _put_text_fit(
            img,
            spec["subtitle"],
            (int(0.1 * w), band_y1 + 2, int(0.8 * w), int(0.12 * h)),
            c1,
            0.05,
        )
        r = int(0.11 * min(w, h * 1.5))
        _logo(img, (w // 2, int(0.16 * h)), max(6, r), c2, c1)
    elif variant == "side":
        img[: int(0.18 * h)] = c3
        _put_text_fit(img, spec["title"], (2, 2, w - 4, int(0.18 * h) - 4), c1, 0.05)
        _small_print(img, (3, int(0.22 * h), w - 6, int(0.45 * h)), c2, rng)
        cv2.rectangle(img, (int(0.1 * w), int(0.72 * h)), (int(0.9 * w), int(0.92 * h)), c1, -1)
        _put_text_fit(
            img, "500 g", (int(0.1 * w), int(0.72 * h), int(0.8 * w), int(0.2 * h)), c2, 0.05
        )
    elif variant == "back":
        _small_print(img, (4, 4, w - 8, int(0.55 * h)), c1, rng)
        _barcode(img, (int(0.15 * w), int(0.62 * h), int(0.7 * w), int(0.25 * h)), rng)
    elif variant == "lid":
        img[:] = c3
        cv2.rectangle(img, (0, int(0.4 * h)), (w, int(0.6 * h)), c1, -1)
        _logo(img, (w // 5, h // 2), max(4, int(0.3 * min(w / 5, h))), c2, c1)
        _put_text_fit(img, spec["title"], (int(0.35 * w), 0, int(0.6 * w), h), c2, 0.05)
    return img


def metal_disc(d: int, rng: np.random.Generator) -> np.ndarray:
    """A can lid (d x d x 3): brushed grey with concentric rings and a tab."""
    yy, xx = np.mgrid[0:d, 0:d]
    r = np.hypot(xx - (d - 1) / 2, yy - (d - 1) / 2) / (d / 2)
    base = 170 + 40 * np.cos(r * 14.0) + rng.normal(0, 5, (d, d))
    img = np.repeat(np.clip(base, 0, 255)[..., None], 3, axis=2).astype(np.uint8)
    cv2.circle(img, (d // 2, d // 2), int(0.42 * d), (110, 110, 115), max(2, d // 40))
    cv2.ellipse(
        img, (d // 2, int(0.32 * d)), (int(0.12 * d), int(0.07 * d)), 0, 0, 360, (90, 90, 95), -1
    )
    return img


# ------------------------------------------------------------------- meshes
def _face(verts, uvs, normal):
    return list(verts), list(uvs), [normal] * 4


def box_mesh(size, atlas_hw):
    """Box with 24 vertices (4 per face) and UVs into the atlas layout.

    Atlas layout (pixels, row 0 at top): row 1 holds front(W) right(D) back(W)
    left(D), each H tall; row 2 holds top(W x D) then bottom(W x D).
    Returns (vertices (24,3) [m], uv (24,2), normals (24,3), faces (12,3), rects).
    """
    w, d, h = (PX_PER_M * s for s in size)
    W, D, H = (int(round(v)) for v in (w, d, h))
    sx, sy, sz = (s / 2 for s in size)
    rect = {  # x0, y0, width, height in atlas pixels
        "front": (0, 0, W, H),
        "right": (W, 0, D, H),
        "back": (W + D, 0, W, H),
        "left": (2 * W + D, 0, D, H),
        "top": (0, H, W, D),
        "bottom": (W, H, W, D),
    }
    ah, aw = atlas_hw

    def uv(px, py):  # atlas pixel -> OBJ texture coordinate (v up)
        return (px / aw, 1.0 - py / ah)

    def quad(name, corners):
        x0, y0, rw, rh = rect[name]
        # corners listed as image: top-left, top-right, bottom-right, bottom-left
        uvq = [uv(x0, y0), uv(x0 + rw, y0), uv(x0 + rw, y0 + rh), uv(x0, y0 + rh)]
        return corners, uvq

    faces = {
        "front": ([(-sx, -sy, sz), (sx, -sy, sz), (sx, -sy, -sz), (-sx, -sy, -sz)], (0, -1, 0)),
        "right": ([(sx, -sy, sz), (sx, sy, sz), (sx, sy, -sz), (sx, -sy, -sz)], (1, 0, 0)),
        "back": ([(sx, sy, sz), (-sx, sy, sz), (-sx, sy, -sz), (sx, sy, -sz)], (0, 1, 0)),
        "left": ([(-sx, sy, sz), (-sx, -sy, sz), (-sx, -sy, -sz), (-sx, sy, -sz)], (-1, 0, 0)),
        "top": ([(-sx, sy, sz), (sx, sy, sz), (sx, -sy, sz), (-sx, -sy, sz)], (0, 0, 1)),
        "bottom": ([(-sx, -sy, -sz), (sx, -sy, -sz), (sx, sy, -sz), (-sx, sy, -sz)], (0, 0, -1)),
    }
    V, T, N, F = [], [], [], []
    for name, (corners, normal) in faces.items():
        c, t = quad(name, corners)
        base = len(V)
        V += c
        T += t
        N += [normal] * 4
        # Outward-facing counter-clockwise triangles: corners are clockwise seen
        # from outside in image order (TL, TR, BR, BL), so reverse.
        F += [(base, base + 2, base + 1), (base, base + 3, base + 2)]
    return np.array(V), np.array(T), np.array(N, float), np.array(F), rect


def cylinder_mesh(radius, height, atlas_hw, side_hw, n=CYLINDER_SEGMENTS):
    """Cylinder about z: side wrapped once by the atlas's top band, two lids below.

    Seam at angle 0 (the +x axis); u grows with the angle about +z.
    """
    ah, aw = atlas_hw
    sh, sw = side_hw
    cap = ah - sh
    V, T, N, F = [], [], [], []
    hz = height / 2
    for k in range(n + 1):
        a = 2 * math.pi * k / n
        c, s = math.cos(a), math.sin(a)
        u = (k / n) * sw / aw
        # The label reads left to right when seen from outside: angle grows
        # to the viewer's right, so map u to the reversed angle.
        u = (1.0 - k / n) * sw / aw
        V += [(radius * c, radius * s, hz), (radius * c, radius * s, -hz)]
        T += [(u, 1.0), (u, 1.0 - sh / ah)]
        N += [(c, s, 0.0), (c, s, 0.0)]
    for k in range(n):
        i = 2 * k
        F += [(i, i + 1, i + 3), (i, i + 3, i + 2)]
    for z, sign, x0 in ((hz, 1.0, 0), (-hz, -1.0, cap)):
        centre = len(V)
        cu, cv = (x0 + cap / 2) / aw, 1.0 - (sh + cap / 2) / ah
        V.append((0.0, 0.0, z))
        T.append((cu, cv))
        N.append((0.0, 0.0, sign))
        for k in range(n):
            a = 2 * math.pi * k / n
            V.append((radius * math.cos(a), radius * math.sin(a), z))
            T.append((cu + 0.5 * cap / aw * math.cos(a), cv + 0.5 * cap / ah * math.sin(a)))
            N.append((0.0, 0.0, sign))
        for k in range(n):
            a_, b_ = centre + 1 + k, centre + 1 + (k + 1) % n
            F.append((centre, a_, b_) if sign > 0 else (centre, b_, a_))
    return np.array(V), np.array(T), np.array(N), np.array(F)


def write_obj(path: Path, V, T, N, F) -> None:
    lines = [f"# generated by generate_props.py: {path.stem}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in V]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in T]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in N]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in tri) for tri in F]
    path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------- MJCF
def prop_xml(name: str, spec: dict) -> str:
    if spec["shape"] == "box":
        half = " ".join(f"{s / 2:.5f}" for s in spec["size"])
        collision = f'<geom name="collision" type="box" size="{half}"'
    else:
        r, h = spec["size"]
        collision = f'<geom name="collision" type="cylinder" size="{r:.5f} {h / 2:.5f}"'
    return f"""<!-- generated by generate_props.py; edit the generator, not this file -->
<mujoco model="{name}">
  <asset>
    <texture name="{name}" type="2d" file="{name}.png"/>
    <material name="{name}" texture="{name}" specular="0.3" shininess="0.4"/>
    <mesh name="{name}" file="{name}.obj"/>
  </asset>
  <worldbody>
    <geom name="visual" type="mesh" mesh="{name}" material="{name}" group="2"
          contype="0" conaffinity="0" mass="0"/>
    {collision} mass="{spec["mass"]}" group="3"
          rgba="0.5 0.5 0.5 1" friction="0.9 0.01 0.0002" condim="4" solref="0.004 1"/>
  </worldbody>
</mujoco>
"""


def generate_prop(name: str, spec: dict, root: Path = HERE) -> dict:
    rng = np.random.default_rng(spec["seed"])
    out = root / name
    out.mkdir(parents=True, exist_ok=True)
    if spec["shape"] == "box":
        w, d, h = (int(round(PX_PER_M * s)) for s in spec["size"])
        atlas = np.zeros((h + d, 2 * (w + d), 3), np.uint8)
        V, T, N, F, rect = box_mesh(spec["size"], atlas.shape[:2])
        variants = {
            "front": "main",
            "back": "back",
            "right": "side",
            "left": "side",
            "top": "lid",
            "bottom": "lid",
        }
        for face, (x0, y0, rw, rh) in rect.items():
            atlas[y0 : y0 + rh, x0 : x0 + rw] = design_panel(rw, rh, spec, rng, variants[face])
        symmetry = "box"
    else:
        r, hgt = spec["size"]
        sw, sh = int(round(PX_PER_M * 2 * math.pi * r)), int(round(PX_PER_M * hgt))
        cap = int(round(PX_PER_M * 2 * r))
        atlas = np.zeros((sh + cap, max(sw, 2 * cap), 3), np.uint8)
        # The label: a main panel and a back panel side by side around the can.
        half = sw // 2
        atlas[:sh, :half] = design_panel(half, sh, spec, rng, "main")
        atlas[:sh, half:sw] = design_panel(sw - half, sh, spec, rng, "back")
        if spec["title"] == "CUP":  # a mug: glazed, no metal lids
            atlas[sh:, :cap] = design_panel(cap, cap, spec, rng, "lid")
            atlas[sh:, cap : 2 * cap] = design_panel(cap, cap, spec, rng, "lid")
        else:
            atlas[sh:, :cap] = metal_disc(cap, rng)
            atlas[sh:, cap : 2 * cap] = metal_disc(cap, rng)
        V, T, N, F = cylinder_mesh(r, hgt, atlas.shape[:2], (sh, sw))
        symmetry = "cylinder"
    cv2.imwrite(str(out / f"{name}.png"), cv2.cvtColor(atlas, cv2.COLOR_RGB2BGR))
    write_obj(out / f"{name}.obj", V, T, N, F)
    (out / "prop.xml").write_text(prop_xml(name, spec))
    return {
        "shape": spec["shape"],
        "size_m": list(spec["size"]),
        "mass_kg": spec["mass"],
        "role": spec["role"],
        "dominant_rgb": list(spec["colors"][0]),
        "symmetry": symmetry,
        "mjcf": f"props/{name}/prop.xml",
        "texture": f"props/{name}/{name}.png",
    }


def generate_all(root: Path = HERE) -> dict[str, dict]:
    """Write every prop and the catalogue under ``root``; return the catalogue."""
    catalog = {name: generate_prop(name, spec, root) for name, spec in PROPS.items()}
    (root / "catalog.json").write_text(json.dumps(catalog, indent=2) + "\n")
    return catalog


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description="regenerate the prop assets")
    ap.add_argument("--out", type=Path, default=HERE, help="output folder (default: here)")
    args = ap.parse_args()
    catalog = generate_all(args.out)
    print(f"wrote {len(catalog)} props to {args.out}")


if __name__ == "__main__":
    main()
