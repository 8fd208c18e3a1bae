# Sourced by the other scripts here, on the offline GPU machine, from the project root:
# installs the carried wheels (.whl/ from ../shared/gpu-wheels.sh, .whl-oidn/ from
# ../shared/oidn-wheels.sh) into /tmp/site once, sets PYTHONPATH, names the card.
[ -d /tmp/site/mitsuba ] || [ ! -d .whl ] ||
    python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl
[ -d /tmp/site/pyoidn ] || [ ! -d .whl-oidn ] ||
    python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl-oidn/*.whl
export PYTHONPATH=/tmp/site:$PWD MI_PCB_CACHE=
# The package's plugins live in plugins/ (an editable install maps them to mi_pcb.plugins);
# on the device's copy of the tree a link does that.
python3 -c 'import mi_pcb.plugins' 2>/dev/null || ln -sfn ../plugins mi_pcb/plugins
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
