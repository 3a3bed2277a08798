#!/usr/bin/env bash
# The README's tour, runnable as it stands against a started service (`make run` in another
# terminal). Every step prints what the service answers.
#
#   examples/tour.sh                          # http://127.0.0.1:8000, an API without keys
#   API=http://host:8000 API_KEY=... examples/tour.sh   # a key of role admin where the API has keys
#
# Needs curl and python3 (for reading one field of a JSON answer); the simulated cards come from
# the project's own `rodpump simulate`.
set -euo pipefail

API=${API:-http://127.0.0.1:8000}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
RODPUMP=${RODPUMP:-$ROOT/.venv/bin/rodpump}
PYTHON=${PYTHON:-python3}
WELL=${WELL:-tour-well-1}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

auth=()
if [ -n "${API_KEY:-}" ]; then auth=(-H "X-API-Key: $API_KEY"); fi

call() {  # curl that fails on an HTTP error and shows its body
    curl -sS --fail-with-body "${auth[@]}" -H 'content-type: application/json' "$@"
}
field() {  # one field of the JSON answer on stdin, e.g. field "['job_id']"
    "$PYTHON" -c "import json, sys; print(json.load(sys.stdin)$1)"
}
wait_for_job() {  # poll a job until it finishes (prints its last state; fails if the job failed)
    local job=$1 state
    for _ in $(seq 1 600); do
        state=$(call "$API/v1/jobs/$job")
        case $(field "['status']" <<<"$state") in
            finished) echo "$state"; return 0 ;;
            failed|canceled|stopped) echo "$state"; return 1 ;;
        esac
        sleep 1
    done
    echo "job $job: no answer in 10 minutes" >&2
    return 1
}
card_of() {  # a simulated card of the seed's well 1# for a condition, as a JSON request body
    "$RODPUMP" simulate --well "$ROOT/examples/wells/seed_well_01.json" --condition "$1" --json \
        | "$PYTHON" -c 'import json, sys; c = json.load(sys.stdin); print(json.dumps({"position": c["position_m"], "load": c["load_n"], "card_id": sys.argv[1]}))' "$2"
}

echo "== 1. register the seed's well 1# (keys carry units; field units such as _in, _ft, _psi work too)"
call -X PUT "$API/v1/wells/$WELL" --data @"$ROOT/examples/wells/seed_well_01.json" | field "['summary']"

echo "== 2. train its own model on cards simulated near its operating point (a job)"
job=$(call -X POST "$API/v1/wells/$WELL/models" | field "['job_id']")
wait_for_job "$job" | "$PYTHON" -c 'import json, sys; r = json.load(sys.stdin)["result"]; print({k: r.get(k) for k in ("version", "classifier", "feature_set", "validation_accuracy", "activated")})'
call "$API/v1/wells/$WELL/models" | field "['active']"

echo "== 3. post a card as SCADA would (a simulated fluid-pound card)"
card_of insufficient_liquid tour-c-1 > "$WORK/card.json"
call -X POST "$API/v1/wells/$WELL/cards" --data @"$WORK/card.json" \
    | "$PYTHON" -c 'import json, sys; a = json.load(sys.stdin); print({k: a[k] for k in ("card_id", "condition", "candidates", "quality", "model")})'
echo "   the same card again returns the stored answer:"
call -X POST "$API/v1/wells/$WELL/cards" --data @"$WORK/card.json" | field "['stored']"

echo "== 4. the well's history, and the card's plot (static load lines and the diagnosis)"
call "$API/v1/wells/$WELL/cards?limit=5" | "$PYTHON" -c 'import json, sys; print([(c["card_id"], c["condition"]) for c in json.load(sys.stdin)["items"]])'
call "$API/v1/wells/$WELL/cards/tour-c-1/plot.png" -o "$WORK/card.png" && echo "   plot: $(wc -c <"$WORK/card.png") bytes of PNG"

echo "== 5. many wells at once, and a card of no registered well (the fleet model: by its shape, or with its rod string and pump)"
card_of normal tour-c-2 > "$WORK/normal.json"
"$PYTHON" - "$WORK/card.json" "$WORK/normal.json" "$WELL" >"$WORK/batch.json" <<'EOF'
import json, sys
cards = [json.load(open(path)) for path in sys.argv[1:3]]
print(json.dumps({"cards": [card | {"well_id": sys.argv[3]} for card in cards]}))
EOF
call -X POST "$API/v1/cards:batch" --data @"$WORK/batch.json" \
    | "$PYTHON" -c 'import json, sys; print([r.get("condition", r.get("error")) for r in json.load(sys.stdin)["results"]])'
"$PYTHON" -c 'import json, sys; c = json.load(open(sys.argv[1])); print(json.dumps({"position": c["position"], "load": c["load"]}))' "$WORK/normal.json" \
    | call -X POST "$API/v1/diagnose" --data @- | field "['condition']"
"$PYTHON" -c 'import json, sys; c, w = (json.load(open(p)) for p in sys.argv[1:3]); print(json.dumps({"position": c["position"], "load": c["load"], "well": {k: w[k] for k in ("rod_string", "pump")}}))' "$WORK/normal.json" "$ROOT/examples/wells/seed_well_01.json" \
    | call -X POST "$API/v1/diagnose" --data @- | "$PYTHON" -c 'import json, sys; a = json.load(sys.stdin); print(a["condition"], a["feature_set"])'

echo "== 6. the production rate: fit the simulator's fault parameter of the diagnosed condition to the card"
job=$(call -X POST "$API/v1/wells/$WELL/cards/tour-c-1/production" | field "['job_id']")
wait_for_job "$job" | "$PYTHON" -c 'import json, sys; r = json.load(sys.stdin)["result"]; print({k: r.get(k) for k in ("condition", "liquid_rate_m3_per_day", "liquid_rate_bbl_per_day")})'

echo "== 7. slow work of another kind: simulate cards on a worker"
job=$(call -X POST "$API/v1/wells/$WELL/simulations" \
    -d '{"conditions": ["normal", "gas_influence"], "cards_per_condition": 2, "severity": [0.2, 0.8], "seed": 1}' \
    | field "['job_id']")
wait_for_job "$job" | field "['status']"

echo "== 8. the metrics"
call "$API/metrics" -o "$WORK/metrics.txt" && grep -m 3 '^rodpump_' "$WORK/metrics.txt"
echo "== tour done"
