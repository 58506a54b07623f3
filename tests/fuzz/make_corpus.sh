#!/usr/bin/env bash
# Regenerates the seeds of the fuzz corpus (tests/fuzz/corpus/<harness>/ok-* and bad-*) from the
# real encoders (fuzz_gen_seeds) and beamgen. Other files there (inputs the fuzzer found) are
# left alone. usage: tests/fuzz/make_corpus.sh BUILD_DIR   (a configured and built tree)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "${1:?usage: make_corpus.sh BUILD_DIR}" && pwd)
corpus=$here/corpus
beamgen=$build/bin/beamgen
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

mkdir -p "$corpus"
rm -f "$corpus"/*/ok-* "$corpus"/*/bad-*
"$build/tests/fuzz/fuzz_gen_seeds" "$corpus"

# A small beam (4 elements, one actuator, one sensor, 1 or 2 modes) keeps the files small.
/usr/bin/python3 - "$here/../../tools/config/beam.toml" "$tmp/small.toml" <<'PY'
import re, sys
s = open(sys.argv[1]).read()
s = s.replace('elements = 10 ', 'elements = 4 ')
s = re.sub(r'\[\[actuators\]\]\nname = "A1"\n.*?\n\n\[\[actuators\]\]\nname = "A2"\n.*?\nto_m = 0.20\n',
           '[[actuators]]\nname = "A1"\nfrom_m = 0.0\nto_m = 0.1\n', s, flags=re.S)
s = re.sub(r'\[\[sensors\]\]\nname = "S1"\n.*?\n\n\[\[sensors\]\]\nname = "S2"\n.*?\nto_m = 0.40\n',
           '[[sensors]]\nname = "S1"\nfrom_m = 0.3\nto_m = 0.4\n', s, flags=re.S)
s = s.replace('modes = 6 ', 'modes = 1 ').replace('samples_per_period = 16 ', 'samples_per_period = 2 ')
open(sys.argv[2], 'w').write(s)
PY
# Seeds, not deployments: written whether or not the small beam's tables pass verification.
"$beamgen" -q -c "$tmp/small.toml" -o "$tmp/m1" --allow-unverified
"$beamgen" -q -c "$tmp/small.toml" -o "$tmp/m2" --set model.modes=2 --set sampling.samples_per_period=4 \
  --set control.voltage_limit_v=inf --allow-unverified
"$beamgen" -q -c "$tmp/small.toml" -o "$tmp/nofull" --set model.full_matrices_max_dof=0 --allow-unverified

/usr/bin/python3 - "$tmp" "$corpus" "$here/../../tools/config/beam.toml" <<'PY'
import copy, json, os, sys
tmp, corpus, default_toml = sys.argv[1:4]

def put(harness, name, text):
    os.makedirs(os.path.join(corpus, harness), exist_ok=True)
    with open(os.path.join(corpus, harness, name), 'wb') as f:
        f.write(text if isinstance(text, bytes) else text.encode())

def dump(d):
    return json.dumps(d, separators=(',', ':'))

# gains.json: as written (compact), and edits the loader must refuse
g1 = json.load(open(f'{tmp}/m1/gains.json'))
g2 = json.load(open(f'{tmp}/m2/gains.json'))
put('gains_json', 'ok-small', dump(g1))
put('gains_json', 'ok-two-modes-no-limit', dump(g2))
def bad_gains(name, edit, base=g1):
    g = copy.deepcopy(base)
    edit(g)
    put('gains_json', 'bad-' + name, dump(g))
bad_gains('version', lambda g: g.update(version=1))
bad_gains('latch-periods-out-of-range', lambda g: g.update(latch_periods=2))
bad_gains('missing-S_u', lambda g: g.pop('S_u'))
bad_gains('dims-over-max', lambda g: g['dims'].update(N=65))
bad_gains('Np-not-N-times-p', lambda g: g['dims'].update(Np=3))
bad_gains('row-too-short', lambda g: g['F_y'][0].pop())
bad_gains('PGamma-not-inverse', lambda g: g['PGamma_inv'][0].__setitem__(0, g['PGamma_inv'][0][0] * 1.01))
bad_gains('hash-not-hex', lambda g: g.update(model_sha256='z' * 64))
bad_gains('rearm-not-bool', lambda g: g.update(rearm=1))
bad_gains('edited-after-hash', lambda g: g['F_y'][0].__setitem__(0, 1e308))  # passes every check but gains_sha256
put('gains_json', 'bad-duplicate-key', dump(g1)[:-1] + ',"n_star":3}')
put('gains_json', 'bad-nan-literal', dump(g1).replace('"tau_s":', '"tau_s":NaN,"x":', 1))
put('gains_json', 'bad-truncated', dump(g1)[:-1])

# model.json: only what the loader reads (the rest is ignored), compact
KEEP = ['format', 'version', 'model_sha256', 'retained_modes', 'state_space', 'full', 'sampling', 'mode_shapes']
def model(path):
    d = json.load(open(path))
    m = {k: d[k] for k in KEEP}
    c = d['controller']
    m['controller'] = {k: c[k] for k in ('model_sha256', 'tau_s', 'N', 'voltage_limit_v', 'latch_periods')}
    return m
m1, m2, nf = model(f'{tmp}/m1/model.json'), model(f'{tmp}/m2/model.json'), model(f'{tmp}/nofull/model.json')
put('model_json', 'ok-small', dump(m1))
put('model_json', 'ok-two-modes', dump(m2))
put('model_json', 'ok-no-full-matrices', dump(nf))
no_zoh = copy.deepcopy(m1)
no_zoh['full'].pop('zoh')
put('model_json', 'ok-no-full-zoh', dump(no_zoh))
def bad_model(name, edit, base=m1):
    m = copy.deepcopy(base)
    edit(m)
    put('model_json', 'bad-' + name, dump(m))
bad_model('edited-A', lambda m: m['state_space']['A'][1].__setitem__(0, m['state_space']['A'][1][0] * 1.001), nf)
bad_model('controller-hash', lambda m: m['controller'].update(model_sha256='0' * 64), nf)
bad_model('odd-n', lambda m: m['state_space'].update(n=3), nf)
bad_model('delta-not-tau-over-N', lambda m: m['sampling'].update(delta_s=m['sampling']['delta_s'] * 2), nf)
bad_model('tip-dof-out-of-range', lambda m: m['full'].update(tip_dof=m['full']['ndof']), no_zoh)
bad_model('M-not-symmetric', lambda m: m['full']['M'][0].__setitem__(1, m['full']['M'][0][1] + 1), no_zoh)
bad_model('full-zoh-Phi-edited', lambda m: m['full']['zoh']['Phi'][0].__setitem__(0, m['full']['zoh']['Phi'][0][0] + 1e-3))
put('model_json', 'bad-gain-table', dump(g1))

# beamgen configuration
small = open(f'{tmp}/small.toml').read()
put('beamgen_config', 'ok-default.toml', open(default_toml).read())
put('beamgen_config', 'ok-small.toml', small)
put('beamgen_config', 'ok-small-with-sets', small + '\0model.modes=2\0control.structure=siso\0surface.poles=[[0.5, 0.1]]')
put('beamgen_config', 'bad-unknown-key.toml', small.replace('[damping]\n', '[damping]\nrayleigh_gamma = 1.0\n'))
put('beamgen_config', 'bad-missing-key.toml', small.replace('rearm = false', ''))
put('beamgen_config', 'bad-negative-length.toml', small.replace('length_m = 0.4', 'length_m = -0.4'))
put('beamgen_config', 'bad-patch-off-grid.toml', small.replace('to_m = 0.1\n', 'to_m = 0.15\n', 1))
put('beamgen_config', 'bad-syntax.toml', small.replace('[beam]', '[beam'))
put('beamgen_config', 'bad-set-unknown-key', small + '\0beam.colour=red')
put('beamgen_config', 'bad-pole-outside', small.replace('poles = []', 'poles = [[1.0, 0.5]]'))
PY
echo "corpus: $(find "$corpus" -type f | wc -l) files, $(cat "$corpus"/*/* | wc -c) bytes"
