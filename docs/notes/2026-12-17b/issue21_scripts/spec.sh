#!/bin/bash
# the spec examples' outputs against the baselines
cd /work/i21b
d=/work/shared/spec/examples
for ex in joint_compliance null; do
  .venv/bin/flexarm diagnose $d/example_$ex.arm.yaml $d/example_$ex.recording.csv > /tmp/i21b_spec_$ex.txt 2>&1
  .venv/bin/flexarm diagnose --json $d/example_$ex.arm.yaml $d/example_$ex.recording.csv > /tmp/i21b_spec_$ex.json 2>&1
  cmp /tmp/i21b_spec_$ex.txt /tmp/i21b_base/spec_$ex.txt && cmp /tmp/i21b_spec_$ex.json /tmp/i21b_base/spec_$ex.json && echo "$ex SAME"
done
