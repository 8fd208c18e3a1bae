"""Gathers at a sparse grid of pixels, interpolated in between (as an irradiance cache).

Indirect light is smooth almost everywhere, so pcb gathers at every `spacing`-th pixel
of each image axis (the last row and column too) and interpolates the others
bilinearly from the four grid pixels around them, each weighted by how well it
stands in for the shading point: a grid point lends its light only where the normals
agree, the shading point lies on its tangent plane and both gather the same kind of
light (with the environment's or without: :mod:`mi_pcb.env_light`). Diffuse light is
interpolated as irradiance (the gather with unit albedo) and multiplied by the shading
point's own albedo, so textures stay sharp. A sample gathers itself instead where the
interpolation cannot be trusted: a glossy BSDF (its gather depends on the view), grid
points around it that cannot stand in for it (a silhouette, a crease, another surface)
where the others lie too far to lend their light from one side, or grid points whose
light differs too much (contact shadows, light boundaries) where it can: where they lie
near what they saw. With ``gather_lattice``, a diffuse one of them whose cell of a finer
lattice (every REFINE_SPACING-th pixel) lies on its surface interpolates that lattice
instead, whose points gather where asked, in the launch of the samples that gather
themselves (an irradiance cache refined where it failed). The others share gathers
within their pixel's group (their
kind, and diffuse or not): the gather of the group's first one where it stands in for
them (the same surface), else that of the first one left, in up to ALONE_ROUNDS rounds
(the samples left after the last take its gather, which may lie on another surface).
Diffuse ones share irradiance, times their own albedo. A grid pixel may gather at
several of its samples (``gather_samples``): it keeps the mean of those its first valid
one stands in for.

:func:`sparse_indirect` needs the per-lane state evaluated (it gathers from it) and
returns the indirect light, ambient occlusion and cost of every lane.
"""

import drjit as dr
import mitsuba as mi

#: A grid point stands in for a shading point whose normal is within about 25 degrees of
#: its own (a curvature the gather raster does not resolve better),
NORMAL_COS = 0.9
#: which lies on its tangent plane to within this fraction of their distance,
PLANE_TOLERANCE = 0.05
#: when the grid points with a share of the bilinear weight that stand in carry at least
#: this share of it,
MIN_WEIGHT = 0.5
#: and their light differs by at most this contrast, (max - min) / (max + min), or they
#: lie within EXTRAPOLATION of their gathers' harmonic mean distance R (below): by an
#: irradiance cache's bound (Ward 1988) their light then varies by less than that over
#: the cell, so a larger difference is the gather raster's noise, which the sample's own
#: gather would only replace with its own. (Counted at any distance, that noise sent
#: 18 % of the Cornell box's pixels at 256x256 to gather alone; now 12.7 %, and 11.7 %
#: with a raster of 32.)
MAX_CONTRAST = 0.1
#: Where some grid point cannot stand in, the others lend their light from one side:
#: its error is then the light's gradient times the distance, which an irradiance cache
#: (Ward 1988) bounds by distance / R (R: the gather's harmonic mean distance to what it
#: saw). Such a grid point lends within MAX_CONTRAST of its R, the error the contrast
#: test allows. (Lent from any distance, the top face of a thin_blind slat, 7 cm across
#: and three pixels tall, read 0.52 where path reads 0.30, and 0.44 with a gather at
#: every pixel, where one row of a cell lay on the slat: the slat above is 5 cm off.)
EXTRAPOLATION = MAX_CONTRAST
#: Gathers a pixel's samples that gather themselves may share per group (rounds, as if
#: each gathered after the last): a pixel on a silhouette holds two surfaces, at a
#: corner three. A gather stands in only for samples of its own surface (a normal within
#: NORMAL_COS, on its tangent plane) and of its group (kind, diffuse or not): with one
#: gather a pixel, sunroom's table legs (1.4 pixels wide at 96x96, lit by a sunlit floor)
#: took the dark floor's light behind them in some pixels and were dashed.
ALONE_ROUNDS = 3
#: No lane (a gatherer not chosen yet).
NO_LANE = 0xFFFFFFFF
#: Pixels between the points of the finer lattice (``gather_lattice``) that diffuse samples
#: the grid cannot serve interpolate from, where every corner of their lattice cell with a
#: weight stands in for them (the cell lies on their surface; a geometric test only, not
#: the grid's contrast and nearness tests): those points gather where such a sample asks
#: for them, in the launch of the samples that gather themselves. Cornell box 1000x1000,
#: gather_spacing 8, 1 spp: 61 637 own gathers before, 31 037 gathers with the lattice.
REFINE_SPACING = 2


def grid_size(width, height, spacing):
    """Grid columns and rows: every `spacing`-th pixel and the last one of each axis."""
    return (width - 2) // spacing + 2 if width > 1 else 1, \
        (height - 2) // spacing + 2 if height > 1 else 1


def _grid_coordinate(c, spacing, size):
    return dr.minimum(c * spacing, size - 1)


def stands_in(q, m, p, n):
    """Whether a gather at q with normal m stands in for shading points (p, n): normals
    within NORMAL_COS, p on q's tangent plane to within PLANE_TOLERANCE of their
    distance."""
    return (dr.dot(n, m) > NORMAL_COS) & \
        (dr.abs(dr.dot(p - q, m)) <= PLANE_TOLERANCE * dr.norm(p - q) + 1e-7)


def cell_corners(film, spacing, lane_pixel):
    """The four corners of the cell of a grid of `spacing` (:func:`grid_size`) around
    pixels `lane_pixel` of a `film` = (width, height): (column, row, pixel x, pixel y,
    bilinear weight) each."""
    width, height = film
    columns, rows = grid_size(width, height, spacing)
    x, y = lane_pixel % width, lane_pixel // width
    c0 = dr.minimum(x // spacing, max(columns - 2, 0))
    r0 = dr.minimum(y // spacing, max(rows - 2, 0))
    c1, r1 = dr.minimum(c0 + 1, columns - 1), dr.minimum(r0 + 1, rows - 1)
    x0, x1 = _grid_coordinate(c0, spacing, width), _grid_coordinate(c1, spacing, width)
    y0, y1 = _grid_coordinate(r0, spacing, height), _grid_coordinate(r1, spacing, height)
    tx = dr.select(x1 > x0, mi.Float(x - x0) / mi.Float(dr.maximum(x1 - x0, 1)), 0.0)
    ty = dr.select(y1 > y0, mi.Float(y - y0) / mi.Float(dr.maximum(y1 - y0, 1)), 0.0)
    return ((c0, r0, x0, y0, (1 - tx) * (1 - ty)), (c1, r0, x1, y0, tx * (1 - ty)),
            (c0, r1, x0, y1, (1 - tx) * ty), (c1, r1, x1, y1, tx * ty))


def _arrival_normal(si, lane=None, active=True):
    """The shading normal on the side the ray arrived from (where pcb gathers), of the
    interactions `si`, or gathered from their evaluated fields at lanes `lane`."""
    n, wi_z = si.sh_frame.n, si.wi.z
    if lane is not None:
        n, wi_z = dr.gather(type(n), n, lane, active), dr.gather(mi.Float, wi_z, lane, active)
    return mi.Vector3f(n * dr.sign(wi_z))


def interpolate(grid, film, spacing, lane_pixel, p, n, active, kind=None):
    """(irradiance, ao, cost, ok) of shading points (p, n) in pixels `lane_pixel` from
    the grid (a dict of evaluated per-grid-point arrays: p, n, light, ao, cost, valid,
    nearness (GatherResult's), and kind where the lanes have a light `kind`, mi.Bool)."""
    columns, _ = grid_size(*film, spacing)
    total = dr.zeros(mi.Color3f, dr.width(p))
    ao, cost, weight = (dr.zeros(mi.Float, dr.width(p)) for _ in range(3))
    lo = dr.full(mi.Float, dr.inf, dr.width(p))
    hi = dr.zeros(mi.Float, dr.width(p))
    every, near = mi.Bool(active), mi.Bool(active)
    for column, row, _, _, w in cell_corners(film, spacing, lane_pixel):
        k = row * columns + column
        valid = active & dr.gather(mi.Bool, grid['valid'], k, active)
        q = dr.gather(mi.Point3f, grid['p'], k, valid)
        m = dr.gather(mi.Vector3f, grid['n'], k, valid)
        offset = p - q
        accept = valid & stands_in(q, m, p, n)
        if kind is not None:
            accept &= dr.gather(mi.Bool, grid['kind'], k, valid) == kind
        every &= accept | (w == 0)
        lends = accept & (w > 0)
        near &= ~lends | (dr.norm(offset) * dr.gather(mi.Float, grid['nearness'], k, lends)
                          <= EXTRAPOLATION)
        w = dr.select(accept, w, 0.0)
        light = dr.gather(mi.Color3f, grid['light'], k, accept)
        total += w * light
        ao += w * dr.gather(mi.Float, grid['ao'], k, accept)
        cost += w * dr.gather(mi.Float, grid['cost'], k, accept)
        weight += w
        # The light's contrast among the grid points that carry weight.
        level = mi.luminance(light)
        counted = accept & (w > 0)
        lo = dr.select(counted, dr.minimum(lo, level), lo)
        hi = dr.select(counted, dr.maximum(hi, level), hi)
    contrast = dr.select(hi > 0, (hi - lo) / (hi + lo), 0.0)
    ok = (every | (near & (weight >= MIN_WEIGHT))) & ((contrast <= MAX_CONTRAST) | near)
    inv = dr.select(weight > 0, dr.rcp(weight), 0.0)
    return total * inv, ao * inv, cost * inv, ok


def _gatherers(alone, group, p, n, spp):
    """Per lane (`alone`, `group`, `p`, `n`: evaluated per-lane arrays, `spp` consecutive
    lanes a pixel): the lane whose gather an alone lane takes, by ALONE_ROUNDS rounds
    decided at once from the lanes' geometry. A pixel's alone lanes of one group, in
    order, take the first of its gatherers that stands in for them (:func:`stands_in`);
    a lane none of them stands in for becomes the next gatherer, and past ALONE_ROUNDS
    gatherers takes the last one. (Gathered round by round, that took three kernels and
    up to five launches a round; :func:`gatherers_reference` is the slow twin.)"""
    lane = dr.arange(mi.UInt32, dr.width(alone))
    none = dr.full(mi.UInt32, NO_LANE, dr.width(alone))

    def body(j, mine, *chosen):
        # Lane j of the pixel, if alone in this lane's group, takes or becomes a gatherer.
        same = dr.gather(mi.Bool, alone, j) & (dr.gather(mi.UInt32, group, j) == group)
        p_j, n_j = dr.gather(mi.Point3f, p, j, same), dr.gather(mi.Vector3f, n, j, same)
        placed, source, chosen = ~same, mi.UInt32(NO_LANE), list(chosen)
        for r in range(ALONE_ROUNDS):
            empty = chosen[r] == NO_LANE
            takes = ~placed & ~empty
            if r < ALONE_ROUNDS - 1:
                takes &= stands_in(dr.gather(mi.Point3f, p, chosen[r], takes),
                                   dr.gather(mi.Vector3f, n, chosen[r], takes), p_j, n_j)
            becomes = ~placed & empty
            source = dr.select(takes, chosen[r], dr.select(becomes, j, source))
            chosen[r] = dr.select(becomes, j, chosen[r])
            placed |= takes | becomes
        mine = dr.select(j == lane, source, mine)
        return (j + 1, mine, *chosen)

    state = dr.while_loop(
        state=(lane - lane % spp, none, *(mi.UInt32(none) for _ in range(ALONE_ROUNDS))),
        cond=lambda j, mine, *chosen: alone & (j <= lane), body=body,
        labels=('j', 'mine') + tuple(f'chosen{r}' for r in range(ALONE_ROUNDS)),
        label='mi_pcb.gatherers')
    return state[1]


def stands_in_reference(q, m, p, n):
    """:func:`stands_in` for one pair of numpy 3-vectors."""
    import numpy as np
    offset = p - q
    return bool(np.dot(n, m) > NORMAL_COS and abs(np.dot(offset, m))
                <= PLANE_TOLERANCE * np.linalg.norm(offset) + 1e-7)


def gatherers_reference(alone, group, p, n, spp):
    """:func:`_gatherers` with numpy, one pixel and one lane at a time (the slow twin)."""
    import numpy as np
    alone, group = np.array(alone), np.array(group)
    p, n = np.array(p).T, np.array(n).T
    source = np.full(len(alone), NO_LANE, dtype=np.uint32)
    for first in range(0, len(alone), spp):
        chosen = {}
        for j in range(first, first + spp):
            if not alone[j]:
                continue
            gatherers = chosen.setdefault(int(group[j]), [])
            for r, q in enumerate(gatherers):
                if r == ALONE_ROUNDS - 1 or stands_in_reference(p[q], n[q], p[j], n[j]):
                    source[j] = q
                    break
            else:
                gatherers.append(j)
                source[j] = j
    return source


def sparse_indirect(si, active, film, spp, spacing, gather_at, diffuse, kind=None,
                    samples=1, lattice=False):
    """Indirect light, ambient occlusion and gather cost of every lane (an evaluated
    wavefront of `spp` consecutive samples per pixel of a `film` = (width, height)).

    ``gather_at(si, active, unit_albedo, kind)`` gathers (a GatherResult) at
    interactions; with `unit_albedo` (True, or a mi.Bool per lane: asked at diffuse
    lanes only) the diffuse lobe is weighted without its albedo; `kind` is that of the
    lanes (None: per their BSDF).
    `diffuse` (mi.Bool per lane: the BSDF has no glossy lobe) and `kind` (mi.Bool per
    lane, or None: one kind), evaluated with `si`, are facts of the lanes' BSDFs that no
    kernel here looks up again. `kind` tells two kinds of gathers apart (pcb: with the
    environment's light or without; False where not `active`); a grid point lends its
    light to lanes of its own kind only. A grid point gathers at the first `samples`
    samples of its pixel (at most `spp`) and keeps the mean of those that its first
    valid one stands in for (:func:`_pooled`). With `lattice` and `spacing` above
    REFINE_SPACING, diffuse lanes that the grid cannot serve interpolate a lattice of
    every REFINE_SPACING-th pixel where their cell of it lies on their surface, rather
    than gathering themselves."""
    width, height = film
    columns, rows = grid_size(width, height, spacing)
    lanes = dr.width(si.p)

    # 1. Gather at the grid pixels' first `samples` samples, diffuse ones as irradiance.
    samples = min(samples, spp)
    k = dr.arange(mi.UInt32, columns * rows * samples)
    point = k // samples
    gx = _grid_coordinate(point % columns, spacing, width)
    gy = _grid_coordinate(point // columns, spacing, height)
    grid_lane = (gy * width + gx) * spp + k % samples
    g_active = dr.gather(mi.Bool, active, grid_lane)
    g_si = dr.gather(mi.SurfaceInteraction3f, si, grid_lane, g_active)
    g_valid = g_active & dr.gather(mi.Bool, diffuse, grid_lane, g_active)
    g_kind = None if kind is None else dr.gather(mi.Bool, kind, grid_lane, g_active)
    g = gather_at(g_si, g_valid, True, g_kind)
    # A gather that does not say how near what it saw lies (a stand-in) lends only where
    # every grid point around a sample does.
    nearness = dr.inf if g.nearness is None else g.nearness
    grid = dict(p=g_si.p, n=_arrival_normal(g_si), light=g.radiance, ao=1.0 - g.occlusion,
                cost=mi.Float(g.cost), valid=g_valid,
                nearness=dr.zeros(mi.Float, dr.width(g_si.p)) + nearness)
    if kind is not None:
        grid['kind'] = g_kind
    dr.eval(*grid.values())
    if samples > 1:
        grid = _pooled(grid, samples)

    # 2. Every lane interpolates; where its samples cannot, a diffuse one asks the
    #    finer lattice's points that stand in for it, and the others gather at the first
    #    of their pixel's samples (of each kind: a sample takes a gather of its own kind
    #    only), and again at the first of those that gather does not stand in for
    #    (another surface); the asked points gather in the same launch.
    lane = dr.arange(mi.UInt32, lanes)
    n = _arrival_normal(si)
    irradiance, ao, cost, ok = interpolate(grid, film, spacing, lane // spp, si.p, n,
                                           active & diffuse, kind)
    alone = active & ~ok
    # A sample shares gathers within its group: its kind, and diffuse or not (irradiance,
    # or light weighted by a BSDF).
    group = mi.UInt32(diffuse) if kind is None else mi.UInt32(diffuse) * 2 + mi.UInt32(kind)
    refine = lattice and spacing > REFINE_SPACING
    refined = _refined(si, n, alone & diffuse, active, diffuse, kind, film, spp) if refine \
        else mi.Bool(False)
    alone &= ~refined
    dr.eval(alone, refined, group, n)
    source, gathers = own_gathers(si, n, alone, spp, diffuse, group, kind, gather_at,
                                  (refined, active & diffuse, film) if refine else None)
    zero = dr.zeros(mi.Float, lanes)
    own_light, own_ao, own_cost = (mi.Color3f(zero), zero, zero) if gathers is None else \
        gathers.at(source, alone)
    if refine and gathers is not None:
        # Refined samples interpolate the lattice's points that stand in for them.
        fine_light, fine_ao, fine_cost = _lattice_light(si, n, refined, active, diffuse, kind,
                                                        film, spp, gathers)
        own_light = dr.select(refined, fine_light, own_light)
        own_ao = dr.select(refined, fine_ao, own_ao)
        own_cost = dr.select(refined, fine_cost, own_cost)
        alone |= refined

    # 3. Irradiance (interpolated, or the pixel's own) times the lane's own albedo; a
    #    glossy lane's own gather is weighted by its BSDF already.
    albedo = si.bsdf().eval_diffuse_reflectance(si, active & diffuse)
    indirect = dr.select(diffuse, albedo, 1.0) * dr.select(alone, own_light, irradiance)
    ao = dr.select(alone, own_ao, ao)
    # Cost: the own gather's, or the grid's shared over the pixels of a cell.
    cost = dr.select(alone, own_cost, cost / (spacing * spacing))
    return (dr.select(active, indirect, 0.0), dr.select(active, ao, 0.0),
            dr.select(active, cost, 0.0))


def _lattice_lenders(si, n, asking, active, diffuse, kind, film, spp):
    """(corner lane, bilinear weight, lends) for the four corners of the REFINE_SPACING
    lattice cell around each lane `asking` (the corner lane: the first sample of the
    corner's pixel); it lends where that sample is active, diffuse, of the lane's `kind`
    and stands in for the lane's point and arrival normal `n`."""
    lenders = []
    for _, _, x, y, w in cell_corners(film, REFINE_SPACING, dr.arange(mi.UInt32, dr.width(n))
                                      // spp):
        corner = (y * film[0] + x) * spp
        valid = asking & (w > 0) & dr.gather(mi.Bool, active, corner, asking)
        valid &= dr.gather(mi.Bool, diffuse, corner, valid)
        if kind is not None:
            valid &= dr.gather(mi.Bool, kind, corner, valid) == kind
        q, m = dr.gather(mi.Point3f, si.p, corner, valid), _arrival_normal(si, corner, valid)
        lenders.append((corner, w, valid & stands_in(q, m, si.p, n)))
    return lenders


def _refined(si, n, asking, active, diffuse, kind, film, spp):
    """The lanes `asking` for which every corner of their lattice cell with a weight
    lends (:func:`_lattice_lenders`; mi.Bool)."""
    refined = mi.Bool(asking)
    for _, w, lends in _lattice_lenders(si, n, asking, active, diffuse, kind, film, spp):
        refined &= lends | (w == 0)
    return refined


def _asked(refined, lattice_able, film, spp):
    """Per lane: whether it is a point of the REFINE_SPACING lattice (the first sample of
    a lattice pixel, `lattice_able`: active and diffuse) that a lane `refined`
    (evaluated) may take light from: a corner with a weight of its lattice cell. Such
    lanes lie in the pixels within REFINE_SPACING - 1 of it on each axis, which it asks.
    (A lattice point asks, rather than being told by a scatter: four scatters into one
    array take a kernel each.)"""
    width, height = film
    lane = dr.arange(mi.UInt32, dr.width(refined))
    x, y = (lane // spp) % width, (lane // spp) // width
    step, reach = REFINE_SPACING, 2 * REFINE_SPACING - 1

    def on_lattice(c, size):
        return (c % step == 0) | (c == size - 1)
    point = (lane % spp == 0) & on_lattice(x, width) & on_lattice(y, height) & lattice_able

    def body(j, found):
        # Sample j % spp of the j // spp-th pixel of the (reach x reach) block around it.
        block = mi.Int32(j // spp)
        nx = mi.Int32(x) + block % reach - (step - 1)
        ny = mi.Int32(y) + block // reach - (step - 1)
        inside = (nx >= 0) & (nx < width) & (ny >= 0) & (ny < height)
        pixel = mi.UInt32(dr.select(inside, ny * width + nx, 0))
        corner = mi.Bool(False)
        for _, _, cx, cy, w in cell_corners(film, step, pixel):
            corner |= (cx == x) & (cy == y) & (w > 0)
        ask = inside & corner
        return j + 1, found | dr.gather(mi.Bool, refined, pixel * spp + j % spp, ask)

    _, found = dr.while_loop(
        state=(mi.UInt32(0), mi.Bool(False)),
        cond=lambda j, found: point & ~found & (j < reach * reach * spp), body=body,
        labels=('j', 'found'), label='mi_pcb.lattice_asked')
    return point & found


def asked_reference(refined, lattice_able, film, spp):
    """:func:`_asked` with numpy, told rather than asking (the slow twin): every corner
    of each refined lane's lattice cell with a weight is asked, where it is a lattice
    point `lattice_able`."""
    import numpy as np
    width, height = film
    refined, able = np.array(refined), np.array(lattice_able)
    columns, rows = grid_size(width, height, REFINE_SPACING)

    def coordinate(c, size):
        return min(c * REFINE_SPACING, size - 1)
    asked = np.zeros(len(refined), bool)
    for lane in np.flatnonzero(refined):
        x, y = (lane // spp) % width, (lane // spp) // width
        c0, r0 = min(x // REFINE_SPACING, max(columns - 2, 0)), \
            min(y // REFINE_SPACING, max(rows - 2, 0))
        c1, r1 = min(c0 + 1, columns - 1), min(r0 + 1, rows - 1)
        x0, x1 = coordinate(c0, width), coordinate(c1, width)
        y0, y1 = coordinate(r0, height), coordinate(r1, height)
        tx = (x - x0) / max(x1 - x0, 1) if x1 > x0 else 0.0
        ty = (y - y0) / max(y1 - y0, 1) if y1 > y0 else 0.0
        for cx, cy, w in ((x0, y0, (1 - tx) * (1 - ty)), (x1, y0, tx * (1 - ty)),
                          (x0, y1, (1 - tx) * ty), (x1, y1, tx * ty)):
            corner = (cy * width + cx) * spp
            if w > 0 and able[corner]:
                asked[corner] = True
    return asked


def _lattice_light(si, n, refined, active, diffuse, kind, film, spp, gathers):
    """(irradiance, ao, cost) of the lanes `refined`: the mean of their lattice lenders'
    gathers (:class:`OwnGathers`, which holds those of every lattice point asked) by
    their weights, the cost shared over the pixels of a lattice cell."""
    total = dr.zeros(mi.Color3f, dr.width(n))
    ao, cost, weight = (dr.zeros(mi.Float, dr.width(n)) for _ in range(3))
    for corner, w, lends in _lattice_lenders(si, n, refined, active, diffuse, kind, film,
                                             spp):
        w = dr.select(lends, w, 0.0)      # lends holds w > 0
        light_k, ao_k, cost_k = gathers.at(corner, lends)
        total += w * light_k
        ao += w * ao_k
        cost += w * cost_k
        weight += w
    inv = dr.select(weight > 0, dr.rcp(weight), 0.0)
    return total * inv, ao * inv, cost * inv / (REFINE_SPACING * REFINE_SPACING)


def _pooled(grid, samples):
    """The grid (a dict of evaluated arrays, `samples` consecutive entries per grid
    point) with one entry per point: the position, normal, validity and kind of its first
    valid sample (its head); the mean light and ao of its valid samples that the head
    stands in for (its own kind), the summed cost of its valid ones and the largest
    nearness of those it keeps (the most cautious)."""
    entry = dr.arange(mi.UInt32, dr.width(grid['valid']))
    points = dr.width(entry) // samples
    none = 0xFFFFFFFF
    first_valid = dr.block_reduce(dr.ReduceOp.Min, dr.select(grid['valid'], entry, none),
                                  samples)
    head = dr.select(first_valid == none, dr.arange(mi.UInt32, points) * samples,
                     first_valid)
    dr.eval(head)
    head_of = dr.gather(mi.UInt32, head, entry // samples)
    takes = grid['valid'] & stands_in(dr.gather(mi.Point3f, grid['p'], head_of),
                                      dr.gather(mi.Vector3f, grid['n'], head_of),
                                      grid['p'], grid['n'])
    if 'kind' in grid:
        takes &= grid['kind'] == dr.gather(mi.Bool, grid['kind'], head_of)
    inv_count = dr.rcp(dr.maximum(dr.block_sum(dr.select(takes, 1.0, 0.0), samples), 1.0))
    pooled = {name: dr.gather(type(value), value, head) for name, value in grid.items()}
    pooled['light'] = dr.block_sum(dr.select(takes, grid['light'], 0.0), samples) * inv_count
    pooled['ao'] = dr.block_sum(dr.select(takes, grid['ao'], 0.0), samples) * inv_count
    pooled['cost'] = dr.block_sum(dr.select(grid['valid'], grid['cost'], 0.0), samples)
    pooled['nearness'] = dr.block_reduce(dr.ReduceOp.Max,
                                         dr.select(takes, grid['nearness'], 0.0), samples)
    dr.eval(*pooled.values())
    return pooled


class OwnGathers:
    """The gathers of a render's lanes that gather for themselves (or for lanes of their
    pixel) and of the lattice lanes asked, run in one launch: `index` (per lane: its
    gather's entry, set at gathering lanes only) into `light`, `ao` and `cost` (per
    gather)."""

    def __init__(self, index, light, ao, cost):
        self.index, self.light, self.ao, self.cost = index, light, ao, cost

    def at(self, lane, active):
        """(light, ao, cost) of the gathers at lanes `lane` (gathering lanes) in `active`."""
        j = dr.gather(mi.UInt32, self.index, lane, active)
        return (dr.gather(mi.Color3f, self.light, j, active),
                dr.gather(mi.Float, self.ao, j, active), dr.gather(mi.Float, self.cost, j, active))


def own_gathers(si, n, alone, spp, diffuse, group, kind, gather_at, lattice=None):
    """(source, gathers) for the lanes `alone`, with arrival normals `n`: the lane whose
    gather each takes (:func:`_gatherers`: one of its pixel and `group`, evaluated
    mi.UInt32 per lane: kind and diffuse or not; with one lane a pixel, its own), and
    the :class:`OwnGathers` of those lanes and, with `lattice` = (refined, lattice_able,
    film), of the lattice points the lanes `refined` ask (:func:`_asked`), every gather in
    one launch (None where there is none). Diffuse lanes get irradiance (the cosine lobe
    of albedo 1), the others their BSDF-weighted gather. `alone`, `n` and `group` are
    evaluated."""
    lanes = dr.width(alone)
    lane = dr.arange(mi.UInt32, lanes)
    # With one lane a pixel each alone lane gathers for itself.
    if spp == 1:
        source, gathers = lane, alone
    else:
        source = _gatherers(alone, group, si.p, n, spp)
        gathers = alone & (source == lane)
    if lattice is not None:
        gathers |= _asked(*lattice, spp)
    if spp > 1 or lattice is not None:
        dr.eval(source, gathers)
    own_lane = dr.compress(gathers)
    if dr.width(own_lane) == 0:
        return source, None
    own_kind = None if kind is None else dr.gather(mi.Bool, kind, own_lane)
    r = gather_at(dr.gather(mi.SurfaceInteraction3f, si, own_lane), True,
                  dr.gather(mi.Bool, diffuse, own_lane), own_kind)
    # Each gathering lane keeps the index of its gather (left unset elsewhere: only the
    # lanes that take a gather read it, at their gatherers).
    index = dr.empty(mi.UInt32, lanes)
    dr.scatter(index, dr.arange(mi.UInt32, dr.width(own_lane)), own_lane)
    own = OwnGathers(index, r.radiance, 1.0 - r.occlusion, mi.Float(r.cost))
    dr.eval(own.index, own.light, own.ao, own.cost)
    return source, own


def alone_gathers(si, n, alone, spp, diffuse, group, kind, gather_at):
    """(light, ao, cost) per lane of the lanes `alone` (zero elsewhere): the gather that
    :func:`own_gathers` gives each (this joins the caller's kernel)."""
    source, gathers = own_gathers(si, n, alone, spp, diffuse, group, kind, gather_at)
    if gathers is None:
        zero = dr.zeros(mi.Float, dr.width(alone))
        return mi.Color3f(zero), zero, zero
    return gathers.at(source, alone)
