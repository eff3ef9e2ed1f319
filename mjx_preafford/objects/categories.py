"""The 18 object categories: procedural generators at real-world sizes, and their metadata.

Split by category (test categories are unseen in training), as in the paper:
  hard-to-grasp train: phone, laptop (closed), keyboard, book, cap
  easy-to-grasp train: bowl, bucket, pot, basket, mug
  hard-to-grasp test:  tray, plate, frisbee, paddle_board
  easy-to-grasp test:  box, bottle, can, display
Hard: lying flat or concave-down, nothing a two-finger gripper with a 70 mm stroke can close on
without help from the environment (every flat object is wider than 70 mm and thinner than the
fingertip clearance). Easy: a rim, handle, lug or a side narrower than 70 mm.

The unseen hard categories come from generators no training category uses, so that "unseen"
tests generalisation to new shapes, not to new sizes: a tray (a base inside a raised rim: open
on top, where every training slab is solid), a paddle board (an elliptic outline with a handle
tab: curved and non-convex, where the training slabs are rectangles) and a frisbee (a shallow
inverted dish on its rim, depth/diameter 0.09-0.15: no training category is dome-up without a
brim); the plate (a shallow dish, in collision a round slab) was already its own shape.
Stretched to a unit cube, mirrored or turned, none of the three overlaps a training object by
more than 0.71 of their union (the plate 0.78: a disc fills pi/4 of its box), where a book and a
phone overlap fully and the bowl turned over (the former inverted_bowl) 0.92
(tests/test_objects.py). All three lie too flat and too wide for the stroke and are lifted by a
rim pinch once they stick out over a feature (docs/mechanisms.md). They replace tablet and
cutting_board (the phone's and book's slab generator at other sizes) and inverted_bowl (the
training bowl upside down).

Each generator draws its dimensions from a seeded `numpy.random.Generator` (uniform ranges of
real products, metres) and returns (visual mesh, convex parts). Parts are exact convex pieces
by construction (a box, a sector of a wall, a strip of a disc), so procedural objects need
no convex decomposition; loaded meshes get theirs from coacd (`decompose.py`). At most 8 parts
per object, so that every object fits a 1-, 4- or 8-box signature.

Densities (kg/m^3) are effective densities of the whole object, chosen so the masses land on
real products: phone 2000 (a 150x71x8 mm phone: 170 g), closed laptop 300 (~0.5 kg, a third of
a real one's: see below), keyboard 500 (hollow: ~0.7 kg), book 800 (~0.8 kg), cap 550 (fabric
shell: ~100 g), bowl and mug 2300 (ceramic walls: 0.3-0.5 kg), plate 2300 (0.44-0.6 kg),
bucket 950 (polyethylene walls), pot 2700 (aluminium, 3 mm walls: ~0.8 kg), basket 400
(wicker), tray 700 (wood: ~0.33 kg), paddle board 700 (wood, 10-14 mm: ~0.33 kg), frisbee 950
(polyethylene, 2.5 mm shell: ~0.16 kg), box 300 (a filled carton), bottle 900 and can 900
(filled), display 450 (~3 kg).

The laptop is light for its kind on purpose: a flat object is lifted by a rim pinch, and the
gripper's two 25 N pads hold at most about 1 N m about the rim there, while a real 1.5 kg laptop
held 2-3 cm in from its rim weighs ~2 N m on it. At 1100 (1.5 kg) and 500 (0.8 kg) no grasp of a
laptop overhanging the edge by 30 % succeeded (0 of 256 each), at 300 (0.5 kg) 21 % did and every
laptop had a successful one among 16 (docs/mechanisms.md). A category that no grasp lifts
anywhere teaches the push module nothing, so the laptop keeps its shape and takes the mass
a gripper of this class can hold by its rim.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import trimesh

from mjx_preafford.core.errors import ObjectError
from mjx_preafford.objects import shapes as S

Generator = Callable[[np.random.Generator], tuple[trimesh.Trimesh, list[np.ndarray]]]


@dataclasses.dataclass(frozen=True)
class Category:
    """Metadata of one category.

    extent_range: range (m) of the object's largest dimension, used to scale loaded meshes.
    rest: how a loaded mesh is put on the table: "flat" (smallest extent vertical), "upright"
      (the model's own up axis vertical), "inverted" (upright, then upside down).
    synsets: ShapeNetCore.v2 synset ids whose models map to this category.
    """

    name: str
    split: str
    difficulty: str
    density: float
    generator: Generator
    extent_range: tuple[float, float]
    rest: str
    synsets: tuple[str, ...] = ()


def u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _slab(rng, length, width, thick):
    """A flat rectangular object lying on its large face (phone, book)."""
    half = (u(rng, *length) / 2, u(rng, *width) / 2, u(rng, *thick) / 2)
    pts = S.box_points(half, (0, 0, half[2]))
    return S.hull_mesh(pts), [pts]


def phone(rng):
    return _slab(rng, (0.135, 0.165), (0.071, 0.080), (0.0075, 0.0095))


def book(rng):
    return _slab(rng, (0.18, 0.26), (0.13, 0.19), (0.015, 0.045))


def laptop(rng):
    """A closed laptop: base and a slightly smaller, thinner lid on top."""
    lx, ly = u(rng, 0.30, 0.36) / 2, u(rng, 0.21, 0.25) / 2
    tb, tl = u(rng, 0.008, 0.012), u(rng, 0.006, 0.009)
    base = S.box_points((lx, ly, tb / 2), (0, 0, tb / 2))
    lid = S.box_points((lx - 0.002, ly - 0.002, tl / 2), (0, 0, tb + tl / 2))
    return S.union_mesh([S.hull_mesh(base), S.hull_mesh(lid)]), [base, lid]


def keyboard(rng):
    """A wedge: higher at the back (+y) than at the front, as keyboards are."""
    lx, ly = u(rng, 0.36, 0.46) / 2, u(rng, 0.12, 0.16) / 2
    hb, hf = u(rng, 0.025, 0.035), u(rng, 0.012, 0.018)
    pts = np.array([[sx * lx, sy * ly, z] for sx in (-1, 1) for sy, top in ((-1, hf), (1, hb)) for z in (0.0, top)])
    return S.hull_mesh(pts), [pts]


def cap(rng):
    """A baseball cap lying crown-up: a half-spheroid shell and a flat brim in front (+x)."""
    r, t = u(rng, 0.085, 0.10), 0.003
    h = r * u(rng, 0.65, 0.80)
    a = np.linspace(0.0, np.pi / 2, 10)
    outer = np.c_[r * np.cos(a), h * np.sin(a)]
    inner = np.c_[(r - t) * np.cos(a[::-1]), (h - t) * np.sin(a[::-1])]
    shell = S.revolve_mesh(np.concatenate([outer, inner[:-1]]))
    brim_depth, brim_half_width, tb = u(rng, 0.06, 0.075), 0.8 * r, 0.004
    b = np.linspace(-np.pi / 2, np.pi / 2, 7)
    outline = np.c_[r * 0.9 + brim_depth * np.cos(b), brim_half_width * np.sin(b)]
    brim = np.concatenate([np.c_[outline, np.zeros(7)], np.c_[outline, np.full(7, tb)]])
    # Collision: the crown as 6 solid slices (nothing enters a cap lying on a table).
    crown = S.revolved_parts(np.concatenate([outer[::3], [[0.0, 0.0]]]), 6, n_sub=2)
    return S.union_mesh([shell, S.hull_mesh(brim)]), crown + [brim]


def _container(rng, r_top, taper, height, wall, n_walls, sections=48):
    """An open vessel: a frustum wall on a flat base. Returns (profile pieces, visual, parts)."""
    rt = u(rng, *r_top)
    rb = rt * u(rng, *taper)
    h, t = u(rng, *height), u(rng, *wall)
    visual = S.revolve_mesh([(0, 0), (rb, 0), (rt, h), (rt - t, h), (rb - t, t), (0, t)], sections)
    base = S.cylinder_points(rb, 0.0, t)
    walls = S.revolved_parts([(rb, 0), (rt, h), (rt - t, h), (rb - t, t)], n_walls)
    return rt, rb, h, t, visual, [base] + walls


def bowl(rng):
    *_, visual, parts = _container(rng, (0.06, 0.09), (0.50, 0.65), (0.05, 0.075), (0.004, 0.006), 6)
    return visual, parts


def tray(rng):
    """A serving tray: a thin base inside a raised rim of four walls (the rim 12-20 mm above the
    table, the base's top 4-6 mm): a rimmed, open-topped shape that no slab generator makes.
    Lying flat its rim is too low and its sides too far apart for the 70 mm stroke; the pinch
    that lifts it closes across rim and base where they stick out over an edge."""
    lx, ly = u(rng, 0.30, 0.40) / 2, u(rng, 0.20, 0.28) / 2
    tb, h, t = u(rng, 0.004, 0.006), u(rng, 0.012, 0.020), u(rng, 0.006, 0.008)
    # Walls stand on the table around the base; the long (x) walls run the full width and the
    # short ones fit between them, so no two parts overlap (the visual's volume is the tray's).
    parts = [S.box_points((lx - t, ly - t, tb / 2), (0, 0, tb / 2))]
    parts += [S.box_points((t / 2, ly, h / 2), (sx * (lx - t / 2), 0, h / 2)) for sx in (-1, 1)]
    parts += [S.box_points((lx - t, t / 2, h / 2), (0, sy * (ly - t / 2), h / 2)) for sy in (-1, 1)]
    return S.union_mesh([S.hull_mesh(p) for p in parts]), parts


def paddle_board(rng):
    """A paddle cutting board: an elliptic board (semi-axes 0.12-0.15 x 0.08-0.10 m, 10-14 mm
    thick) with a handle tab 35-45 mm wide on +x: a curved, non-convex outline, where every
    training slab is a rectangle. Collision: the ellipse cut into 5 convex strips across x
    (narrower at the ends, so the boxes fitted to them follow the curve) and the handle.
    The handle fits the stroke, but a pinch there holds a board whose centre of mass lies
    ~0.2 m away only by the pads' torsional friction: it swings down. Thin and light for a
    cutting board (~0.33 kg) for the laptop's reason (module doc): a rim pinch holds ~1 N m."""
    a, b, t = u(rng, 0.12, 0.15), u(rng, 0.08, 0.10), u(rng, 0.010, 0.014)
    w, length = u(rng, 0.035, 0.045), u(rng, 0.07, 0.09)
    # Beyond x0 the ellipse is narrower than the handle, which covers it: the strips end there.
    x0 = a * np.sqrt(1.0 - (w / (2 * b)) ** 2)
    breaks = a * np.sin(np.linspace(-np.pi / 2, np.arcsin(x0 / a), 6))
    parts = []
    for xa, xb in zip(breaks[:-1], breaks[1:]):
        xs = np.linspace(xa, xb, 4)
        ys = b * np.sqrt(np.clip(1.0 - (xs / a) ** 2, 0.0, 1.0))
        ys = np.maximum(ys, 1e-3)  # the tip at x = -a: two points 2 mm apart, not one
        ring = np.concatenate([np.c_[xs, ys], np.c_[xs[::-1], -ys[::-1]]])
        parts.append(np.concatenate([np.c_[ring, np.zeros(len(ring))], np.c_[ring, np.full(len(ring), t)]]))
    parts.append(S.box_points((length / 2, w / 2, t / 2), (x0 + length / 2, 0, t / 2)))
    return S.union_mesh([S.hull_mesh(p) for p in parts]), parts


def frisbee(rng):
    """A flying disc lying dome-up: a shell 2.5 mm thick, a nearly flat top 22-27 cm across and a
    rolled lip 25-32 mm deep whose rim stands on the table: an inverted dish far flatter than any
    bowl (depth/diameter 0.09-0.15; a bowl's is 0.28-0.63) and with no brim (the cap). Collision:
    the outer profile as 8 solid pie slices (nothing enters it from below on a table); the boxes
    fitted to them reach up to 0.22 r past the rim between the slices' corners, which the
    measured reach includes (docs/mechanisms.md)."""
    r, h, t = u(rng, 0.11, 0.135), u(rng, 0.025, 0.032), 0.0025
    # The outer profile from the rim up to the centre of the top (radius, height), m.
    outer = np.array([(r, 0.0), (r, 0.35 * h), (0.985 * r, 0.65 * h), (0.95 * r, 0.85 * h), (0.88 * r, 0.96 * h),
                      (0.6 * r, h - 0.001), (0.0, h)])
    inner = np.array([(0.0, h - t), (0.6 * r, h - t - 0.001), (0.87 * r, 0.96 * h - t), (0.935 * r, 0.85 * h - t),
                      (r - t - 0.0015, 0.65 * h - t), (r - t, 0.35 * h - t), (r - t, 0.0)])
    visual = S.revolve_mesh(np.concatenate([outer, inner]))
    slices = S.revolved_parts(np.concatenate([[(0.0, 0.0)], outer]), 8, n_sub=2)
    return visual, slices


def bucket(rng):
    *_, visual, parts = _container(rng, (0.10, 0.13), (0.75, 0.85), (0.18, 0.25), (0.003, 0.004), 6)
    return visual, parts


def pot(rng):
    """A cooking pot: straight wall, base, two side lugs below the rim."""
    rt, _, h, _, visual, parts = _container(rng, (0.08, 0.11), (0.97, 1.0), (0.08, 0.13), (0.003, 0.004), 5)
    lug_len, lug_w, lug_t = 0.03, 0.045, 0.012
    zc = h - 0.015
    lugs = [S.box_points((lug_len / 2 + 0.005, lug_w / 2, lug_t / 2), (s * (rt + lug_len / 2 - 0.005), 0, zc)) for s in (-1, 1)]
    return S.union_mesh([visual] + [S.hull_mesh(p) for p in lugs]), parts + lugs


def mug(rng):
    """A mug: a cylinder wall, base, a handle block on +x."""
    rt, _, h, _, visual, parts = _container(rng, (0.038, 0.048), (0.97, 1.0), (0.085, 0.11), (0.004, 0.006), 6)
    handle = S.box_points((0.016, 0.006, 0.32 * h), (rt + 0.012, 0, 0.5 * h))
    return S.union_mesh([visual, S.hull_mesh(handle)]), parts + [handle]


def basket(rng):
    """A rectangular basket: base, four walls and a handle bar on two posts above it."""
    lx, ly, h = u(rng, 0.22, 0.30) / 2, u(rng, 0.15, 0.22) / 2, u(rng, 0.08, 0.14)
    t, arch = 0.006, u(rng, 0.08, 0.12)
    parts = [S.box_points((lx, ly, t / 2), (0, 0, t / 2)),
             S.box_points((t / 2, ly, h / 2), (lx - t / 2, 0, h / 2)),
             S.box_points((t / 2, ly, h / 2), (-lx + t / 2, 0, h / 2)),
             S.box_points((lx - t, t / 2, h / 2), (0, ly - t / 2, h / 2)),
             S.box_points((lx - t, t / 2, h / 2), (0, -ly + t / 2, h / 2)),
             S.box_points((0.008, ly, 0.008), (0, 0, h + arch)),
             S.box_points((0.008, 0.006, arch / 2), (0, ly - 0.006, h + arch / 2)),
             S.box_points((0.008, 0.006, arch / 2), (0, -ly + 0.006, h + arch / 2))]
    return S.union_mesh([S.hull_mesh(p) for p in parts]), parts


def _disc_strips(radius: float, height: float, n: int = 7) -> list[np.ndarray]:
    """A solid disc (radius, height m) on z = 0 cut across x into n convex strips, narrower
    toward the ends (equal steps of the angle), so the boxes fitted to them follow the circle
    and none reaches past it. -> n point sets (16, 3)."""
    breaks = radius * np.sin(np.linspace(-np.pi / 2, np.pi / 2, n + 1))
    parts = []
    for xa, xb in zip(breaks[:-1], breaks[1:]):
        xs = np.linspace(xa, xb, 4)
        ys = np.maximum(radius * np.sqrt(np.clip(1.0 - (xs / radius) ** 2, 0.0, 1.0)), 1e-3)
        ring = np.concatenate([np.c_[xs, ys], np.c_[xs[::-1], -ys[::-1]]])
        parts.append(np.concatenate([np.c_[ring, np.zeros(len(ring))], np.c_[ring, np.full(len(ring), height)]]))
    return parts


def plate(rng):
    """A dinner plate: a shallow dish on a foot ring, with a rim band 4 mm tall at its edge.
    Collision: the disc up to the rim's height in 7 strips (`_disc_strips`): the foot's slope
    under the rim is left to the visual, since boxes fitted to pie slices of the dish (as
    before 2026-12-22) were tilted and reached 2.7 cm past the rim and 6 mm below the foot, and
    no collector pinch of a plate overhanging the edge succeeded (0 of 16 states)."""
    r, h = u(rng, 0.10, 0.135), u(rng, 0.015, 0.025)
    band = 0.004
    profile = [(0, 0), (0.6 * r, 0), (r, h - band), (r, h), (r - 0.01, h), (0.6 * r, 0.005), (0, 0.005)]
    return S.revolve_mesh(profile), _disc_strips(r, h)


def box(rng):
    """An upright carton, its narrow side (40-65 mm) fits the 70 mm stroke."""
    half = (u(rng, 0.04, 0.065) / 2, u(rng, 0.06, 0.10) / 2, u(rng, 0.10, 0.18) / 2)
    pts = S.box_points(half, (0, 0, half[2]), yaw=u(rng, 0, np.pi))
    return S.hull_mesh(pts), [pts]


def bottle(rng):
    r, hb = u(rng, 0.028, 0.033), u(rng, 0.14, 0.18)
    hs, rn, hn = u(rng, 0.03, 0.05), u(rng, 0.012, 0.015), u(rng, 0.03, 0.05)
    profile = [(0, 0), (r, 0), (r, hb), (rn, hb + hs), (rn, hb + hs + hn), (0, hb + hs + hn)]
    parts = [S.cylinder_points(r, 0, hb), S.frustum_points(r, rn, hb, hb + hs), S.cylinder_points(rn, hb + hs, hb + hs + hn)]
    return S.revolve_mesh(profile), parts


def can(rng):
    r, h = u(rng, 0.026, 0.033), u(rng, 0.10, 0.13)
    return S.revolve_mesh([(0, 0), (r, 0), (r, h), (0, h)]), [S.cylinder_points(r, 0, h)]


def display(rng):
    """A monitor on a stand: base plate, neck, and a panel whose top edge a gripper can pinch."""
    wp, hp, tp = u(rng, 0.40, 0.55) / 2, u(rng, 0.25, 0.34) / 2, u(rng, 0.02, 0.04) / 2
    z_panel = u(rng, 0.06, 0.10)
    base = S.box_points((0.10, 0.125, 0.01), (0, 0, 0.01))
    neck = S.box_points((0.01, 0.02, (z_panel + 0.05 - 0.02) / 2), (-tp - 0.01, 0, 0.02 + (z_panel + 0.05 - 0.02) / 2))
    panel = S.box_points((tp, wp, hp), (0, 0, z_panel + hp))
    return S.union_mesh([S.hull_mesh(p) for p in (base, neck, panel)]), [base, neck, panel]


CATEGORIES: dict[str, Category] = {c.name: c for c in [
    Category("phone", "train", "hard", 2000.0, phone, (0.135, 0.165), "flat", ("04401088",)),
    Category("laptop", "train", "hard", 300.0, laptop, (0.30, 0.36), "flat", ("03642806",)),
    Category("keyboard", "train", "hard", 500.0, keyboard, (0.36, 0.46), "flat", ("03085013",)),
    Category("book", "train", "hard", 800.0, book, (0.18, 0.26), "flat"),
    Category("cap", "train", "hard", 550.0, cap, (0.23, 0.28), "upright", ("02954340",)),
    Category("bowl", "train", "easy", 2300.0, bowl, (0.12, 0.18), "upright", ("02880940",)),
    Category("bucket", "train", "easy", 950.0, bucket, (0.20, 0.26), "upright", ("02747177",)),
    Category("pot", "train", "easy", 2700.0, pot, (0.20, 0.28), "upright", ("03991062",)),
    Category("basket", "train", "easy", 400.0, basket, (0.22, 0.30), "upright", ("02801938",)),
    Category("mug", "train", "easy", 2300.0, mug, (0.09, 0.12), "upright", ("03797390",)),
    Category("tray", "test", "hard", 700.0, tray, (0.30, 0.40), "flat"),
    Category("plate", "test", "hard", 2300.0, plate, (0.20, 0.27), "flat"),
    Category("frisbee", "test", "hard", 950.0, frisbee, (0.22, 0.27), "upright"),
    Category("paddle_board", "test", "hard", 700.0, paddle_board, (0.31, 0.39), "flat"),
    Category("box", "test", "easy", 300.0, box, (0.10, 0.18), "upright"),
    Category("bottle", "test", "easy", 900.0, bottle, (0.20, 0.28), "upright", ("02876657",)),
    Category("can", "test", "easy", 900.0, can, (0.10, 0.13), "upright", ("02946921",)),
    Category("display", "test", "easy", 450.0, display, (0.40, 0.55), "upright", ("03211117",)),
]}


def get_category(name: str) -> Category:
    """The category of that name; an ObjectError listing the known names otherwise."""
    try:
        return CATEGORIES[name]
    except KeyError:
        raise ObjectError(f"unknown object category {name!r}; known: {', '.join(CATEGORIES)}") from None


def categories(split: str | None = None, difficulty: str | None = None) -> list[str]:
    """Category names filtered by split ("train"/"test") and difficulty ("hard"/"easy")."""
    if split not in (None, "train", "test"):
        raise ObjectError(f"unknown split {split!r}; expected 'train' or 'test'")
    if difficulty not in (None, "hard", "easy"):
        raise ObjectError(f"unknown difficulty {difficulty!r}; expected 'hard' or 'easy'")
    return [c.name for c in CATEGORIES.values()
            if (split is None or c.split == split) and (difficulty is None or c.difficulty == difficulty)]
