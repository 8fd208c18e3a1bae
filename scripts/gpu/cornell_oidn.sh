# Issue 9's Cornell box figures with OIDN on CUDA: converged at 2000x2000 (20 000 surfels,
# 1 and 2 spp, emitter_samples 1 and 4, gather_spacing 4, 8 and 16; each pcb + OIDN with
# its bake against path + OIDN at that time) and 512x512 (1 and 4 spp), each with gather
# throughput and kernel launches; then the bake's stages. Carry .whl-oidn, within 30 s of a call that
# installed .whl (or both):
#   bash scripts/gpu/cornell_oidn.sh
source scripts/gpu/setup.sh
python3 -c "import pyoidn" || echo "pyoidn missing: OIDN rows left out"
python3 -m mi_pcb.bench pcb -m cuda_ad_rgb --res 2000 --surfels 20000 --spp 1,2 --max-depth -1 \
    --emitter-samples 1,4 --ref-spp 2048 --repeats 3 --gather-spacing 4,8,16 2>&1 | tee "$OUT/bench_pcb_2000_oidn.txt"
python3 -m mi_pcb.bench pcb -m cuda_ad_rgb --res 512 --surfels 20000 --spp 1,4 --max-depth -1 \
    --ref-spp 4096 --repeats 3 2>&1 | tee "$OUT/bench_pcb_512_oidn.txt"
python3 -m mi_pcb.bench bake -m cuda_ad_rgb --sizes 20000,200000 2>&1 | tee "$OUT/bench_bake.txt"
