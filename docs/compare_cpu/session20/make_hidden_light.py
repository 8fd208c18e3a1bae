"""A room whose light hides behind a partition that stops 0.25 below the ceiling (the
right half, where the camera looks, is lit only over it): writes hidden_light.xml beside
this file (docs/compare_cpu/session17/make.py's room; max_solid_angle and surfels as
$msa and $surf). Probe: python docs/compare_cpu/session17/probe.py
docs/compare_cpu/session20/hidden_light.xml 16 4096 [msa=0.003]."""
import os
src = open('/work/main/docs/compare_cpu/session17/make.py').read()
head = src[:src.index('def boxes_mesh')]
ns = {'__file__': '/work/main/docs/compare_cpu/session17/make.py'}
exec(head.replace("mi.set_variant('llvm_ad_rgb')", ''), ns)
HEAD, rect = ns['HEAD'], ns['rect']
HEAD = HEAD.replace('<integrator type="pcb"><integer name="max_depth" value="$max_depth"/></integrator>',
                    '<integrator type="pcb"><integer name="max_depth" value="$max_depth"/>'
                    '<float name="max_solid_angle" value="$msa"/><integer name="surfels" value="$surf"/>'
                    '</integrator>').replace('<default name="max_depth" value="-1"/>',
                                             '<default name="max_depth" value="-1"/>'
                                             '<default name="msa" value="0.03"/><default name="surf" value="0"/>')
s = ns['room'](light=False)
# a light on the left half's ceiling, behind a partition (x = -0.3) that stops 0.25 below the ceiling
s += rect('light', 'white', '<scale x="0.25" y="0.25"/><rotate x="1" angle="90"/><translate x="-1.3" y="0.999"/>', '30')
s += rect('partition', 'white', '<scale x="2" y="0.875"/><rotate y="1" angle="90"/><translate x="-0.3" y="-0.125"/>')
open(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'hidden_light.xml'), 'w').write(HEAD.format(fov=70, o='1.2, 0, 1.9', t='0.6, -0.3, -1') + s + '</scene>\n')
