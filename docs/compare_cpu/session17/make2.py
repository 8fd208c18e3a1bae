import numpy as np, mitsuba as mi
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
mi.set_variant('llvm_ad_rgb')
exec(open('make.py').read().split('rng = np.random')[0])
# a checker-textured emitter panel on the ceiling (emission varies over it) and a bump-mapped floor
tex = np.zeros((64, 64, 3), np.float32)
yy, xx = np.mgrid[:64, :64]
tex[...] = ((xx // 8 + yy // 8) % 2)[..., None] * np.array([1.0, 0.8, 0.5]) * 30
mi.util.write_bitmap('emit.exr', tex, write_async=False)
h = (np.sin(xx / 3.0) * np.sin(yy / 3.0) * 0.5 + 0.5).astype(np.float32)
mi.util.write_bitmap('height.exr', np.repeat(h[..., None], 3, -1), write_async=False)
n = np.zeros((64, 64, 3), np.float32)
gx = np.cos(xx / 3.0) * np.sin(yy / 3.0) / 6; gy = np.sin(xx / 3.0) * np.cos(yy / 3.0) / 6
nn = np.stack([-gx * 3, -gy * 3, np.ones_like(gx)], -1); nn /= np.linalg.norm(nn, axis=-1, keepdims=True)
mi.util.write_bitmap('normal.exr', (nn * 0.5 + 0.5).astype(np.float32), write_async=False)
r = room(light=False).replace(
    "<shape type=\"rectangle\" id=\"floor\"><transform name=\"to_world\"><scale x=\"2\" y=\"2\"/><rotate x=\"1\" angle=\"-90\"/><translate y=\"-1\"/></transform><ref id=\"white\"/>",
    "<shape type=\"rectangle\" id=\"floor\"><transform name=\"to_world\"><scale x=\"2\" y=\"2\"/><rotate x=\"1\" angle=\"-90\"/><translate y=\"-1\"/></transform>"
    "<bsdf type=\"normalmap\"><texture name=\"normalmap\" type=\"bitmap\"><boolean name=\"raw\" value=\"true\"/><string name=\"filename\" value=\"normal.exr\"/></texture><ref id=\"white\"/></bsdf>")
assert r != room(light=False)
open('texlight.xml', 'w').write(HEAD.format(fov=70, o='0, 0.2, 1.9', t='0, -0.3, -1') + r +
    '<shape type="rectangle"><transform name="to_world"><scale x="0.8" y="0.8"/><rotate x="1" angle="90"/><translate y="0.999"/></transform><ref id="white"/>'
    '<emitter type="area"><texture name="radiance" type="bitmap"><string name="filename" value="emit.exr"/><string name="filter_type" value="nearest"/></texture></emitter></shape>\n</scene>\n')
# street canyon: two long blocks on a ground, sun low + sky
canyon = '''<emitter type="directional"><vector name="direction" x="0.5" y="-0.6" z="-0.3"/><rgb name="irradiance" value="6, 5.5, 5"/></emitter>
<emitter type="constant"><rgb name="radiance" value="0.3, 0.4, 0.6"/></emitter>
<shape type="rectangle"><transform name="to_world"><scale x="40" y="40"/><rotate x="1" angle="-90"/></transform><ref id="white"/></shape>
<shape type="cube"><transform name="to_world"><scale x="3" y="8" z="20"/><translate x="-5" y="8"/></transform><ref id="red"/></shape>
<shape type="cube"><transform name="to_world"><scale x="3" y="6" z="20"/><translate x="5" y="6"/></transform><ref id="white"/></shape>
'''
open('canyon.xml', 'w').write(HEAD.format(fov=60, o='0, 1.7, 18', t='0, 3, 0') + canyon + '</scene>\n')
