import numpy as np, mitsuba as mi
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
mi.set_variant('llvm_ad_rgb')
HEAD = '''<scene version="3.0.0">
<default name="res" value="64"/><default name="spp" value="16"/><default name="max_depth" value="-1"/>
<integrator type="pcb"><integer name="max_depth" value="$max_depth"/></integrator>
<sensor type="perspective"><float name="fov" value="{fov}"/>
<transform name="to_world"><lookat origin="{o}" target="{t}" up="0, 1, 0"/></transform>
<sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
<film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="gaussian"/></film></sensor>
<bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.75"/></bsdf>
<bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.7, 0.15, 0.1"/></bsdf>
<bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.15, 0.6, 0.2"/></bsdf>
'''
def rect(name, bsdf, tf, emit=None):
    e = f'<emitter type="area"><rgb name="radiance" value="{emit}"/></emitter>' if emit else ''
    return f'<shape type="rectangle" id="{name}"><transform name="to_world">{tf}</transform><ref id="{bsdf}"/>{e}</shape>\n'
def room(w=2, h=1, d=2, light=True):
    s = rect('floor', 'white', f'<scale x="{w}" y="{d}"/><rotate x="1" angle="-90"/><translate y="{-h}"/>')
    s += rect('ceiling', 'white', f'<scale x="{w}" y="{d}"/><rotate x="1" angle="90"/><translate y="{h}"/>')
    s += rect('back', 'white', f'<scale x="{w}" y="{h}"/><translate z="{-d}"/>')
    s += rect('front', 'white', f'<scale x="{w}" y="{h}"/><rotate y="1" angle="180"/><translate z="{d}"/>')
    s += rect('left', 'red', f'<scale x="{d}" y="{h}"/><rotate y="1" angle="90"/><translate x="{-w}"/>')
    s += rect('right', 'green', f'<scale x="{d}" y="{h}"/><rotate y="1" angle="-90"/><translate x="{w}"/>')
    if light:
        s += rect('light', 'white', f'<scale x="0.3" y="0.3"/><rotate x="1" angle="90"/><translate y="{h - 0.001}"/>', '15')
    return s
def boxes_mesh(path, boxes):
    V, F = [], []
    for (c, e) in boxes:
        c, e = np.asarray(c), np.asarray(e)
        base = len(V) 
        for axis in range(3):
            for sign in (-1, 1):
                u, v = [(a) for a in range(3) if a != axis]
                corners = []
                for (a, b) in [(-1, -1), (1, -1), (1, 1), (-1, 1)]:
                    p = np.zeros(3); p[axis] = sign; p[u] = a; p[v] = b
                    corners.append(c + p * e)
                n0 = len(V); V.extend(corners)
                # outward winding
                n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
                tri = [(n0, n0 + 1, n0 + 2), (n0, n0 + 2, n0 + 3)]
                if n[axis] * sign < 0: tri = [(a, cc, b) for a, b, cc in tri]
                F.extend(tri)
    m = mi.Mesh('boxes', len(V), len(F))
    p = mi.traverse(m)
    p['vertex_positions'] = np.asarray(V, np.float32).ravel()
    p['faces'] = np.asarray(F, np.uint32).ravel()
    p.update(); m.write_ply(path)
rng = np.random.default_rng(3)
# P1 clutter: 150 small boxes in one mesh, on the floor and on a shelf
boxes = []
for i in range(120):
    e = rng.uniform(0.02, 0.08, 3)
    c = [rng.uniform(-1.8, 1.8), -1 + e[1], rng.uniform(-1.8, 0.5)]
    boxes.append((c, e))
boxes.append(([0, 0.0, -1.85], [1.5, 0.02, 0.15]))  # shelf
for i in range(40):
    e = [0.02, rng.uniform(0.08, 0.15), 0.1]
    boxes.append(([-1.4 + 0.07 * i, 0.02 + e[1], -1.85], e))
boxes_mesh('clutter.ply', boxes)
open('clutter.xml', 'w').write(HEAD.format(fov=70, o='0, 0.3, 1.9', t='0, -0.5, -1') + room() +
    '<shape type="ply"><string name="filename" value="clutter.ply"/><ref id="white"/></shape>\n</scene>\n')
# P2 spot: a spot light on the back wall, no other light
open('spot.xml', 'w').write(HEAD.format(fov=70, o='0, 0, 1.9', t='0, -0.2, -1') + room(light=False) +
    '<emitter type="spot"><transform name="to_world"><lookat origin="1.5, 0.8, 1.5" target="-0.5, -0.6, -1.6"/></transform>'
    '<rgb name="intensity" value="30"/><float name="cutoff_angle" value="15"/><float name="beam_width" value="12"/></emitter>\n</scene>\n')
# P3 corridor: long hallway lit at its far end only
open('corridor.xml', 'w').write(HEAD.format(fov=50, o='0, 0, 9.5', t='0, 0, 0') + room(w=0.7, h=1, d=10, light=False) +
    rect('light', 'white', '<scale x="0.6" y="0.9"/><translate z="-9.99"/>', '20') + '</scene>\n')
# P4 materials: roughplastic, principled metallic, roughconductor spheres in the room
open('materials.xml', 'w').write(HEAD.format(fov=70, o='0, 0.2, 1.9', t='0, -0.5, -1') + room() +
    '<shape type="sphere"><point name="center" x="-1" y="-0.6" z="-0.8"/><float name="radius" value="0.4"/>'
    '<bsdf type="roughplastic"><rgb name="diffuse_reflectance" value="0.2, 0.3, 0.8"/><float name="alpha" value="0.2"/></bsdf></shape>'
    '<shape type="sphere"><point name="center" x="0" y="-0.6" z="-1"/><float name="radius" value="0.4"/>'
    '<bsdf type="principled"><rgb name="base_color" value="0.9, 0.6, 0.2"/><float name="metallic" value="0.7"/><float name="roughness" value="0.4"/></bsdf></shape>'
    '<shape type="sphere"><point name="center" x="1" y="-0.6" z="-0.8"/><float name="radius" value="0.4"/>'
    '<bsdf type="roughconductor"><float name="alpha" value="0.3"/></bsdf></shape>\n</scene>\n')
