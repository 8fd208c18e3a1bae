# Issue 9's curves: the suite at 512x512, all four methods (pcb, pcb + OIDN, path,
# path + OIDN), box filter, references rendered at 8192 spp in the same process. A call
# holds about four scenes; join the CSVs (one header) and plot them
# with `mi-pcb plot JOINED.csv`:
#   bash scripts/gpu/compare_suite.sh a cornell_box bleeding_room glossy env_map
source scripts/gpu/setup.sh
# pcb's rungs: its time budget's low end (few surfels, 1, 4 and 16 spp; the other rungs
# run at compare's --pcb-spp, 64) up to its accuracy (200 000 surfels, a gather every pixel).
LADDER='surfels=5000,spp=1;surfels=20000,spp=1;surfels=20000,spp=4;surfels=20000,spp=16'
LADDER+=';surfels=20000;surfels=50000,gather_spacing=2;surfels=200000,gather_spacing=1'
name=$1; shift
files=(); for scene in "$@"; do files+=("scenes/$scene.xml"); done
python3 -m mi_pcb.cli compare -m cuda_ad_rgb --res 512 --ref-spp 8192 -o "$OUT/compare_$name" \
    --pcb-ladder "$LADDER" \
    --path-spp 1,2,4,8,16,32,64,128,256 "${files[@]}" 2>&1 | tee "$OUT/compare_$name.log"
