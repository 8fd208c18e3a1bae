# The test suite's cuda_ad_rgb twins, stopped after $1 seconds (default 330), of the test
# files named after it (default: all), into $OUT/pytest_cuda_FIRST.txt (FIRST: the first file):
#   bash scripts/gpu/tests.sh 330 tests/test_cli.py tests/test_gather.py   (carry .whl)
source scripts/gpu/setup.sh
limit=${1:-330}; shift || true
files=("$@"); [ ${#files[@]} -gt 0 ] || files=(tests)
log="$OUT/pytest_cuda_$(basename "${files[0]}" .py).txt"
( time timeout "$limit" python3 -m pytest -q -p no:cacheprovider "${files[@]}" -k cuda ) \
    > "$log" 2>&1
tail -5 "$log"
