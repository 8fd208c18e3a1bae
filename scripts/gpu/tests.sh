# The test suite's cuda_ad_rgb twins, stopped after $1 seconds (default 330):
#   bash scripts/gpu/tests.sh 330        (carry .whl)
source scripts/gpu/setup.sh
( time timeout "${1:-330}" python3 -m pytest -q -p no:cacheprovider tests -k cuda ) \
    > "$OUT/pytest_cuda.txt" 2>&1
tail -5 "$OUT/pytest_cuda.txt"
