.PHONY: install run test bench lint

install:
	python3 -m pip install .

run: install
	exorun

test:
	bash scripts/test.sh

bench:  # every script records its headline rows; bench/table.py prints them as one table at the end
	python3 bench/table.py --clear
	python3 bench/bench_foundation.py
	python3 bench/bench_tracking.py
	python3 bench/bench_policy.py
	python3 bench/bench_studies.py
	python3 bench/bench_vlm.py
	python3 bench/bench_hardware.py
	python3 bench/bench_speech.py
	python3 bench/asr_ablation.py
	python3 bench/bench_loop.py
	python3 bench/bench_startup.py
	python3 bench/bench_sweep.py
	python3 bench/bench_analysis.py --cohorts 3 30 --repeats 3  # --cohorts 100: ~6 min more (the reference)
	python3 bench/table.py

lint:
	python3 -m ruff check . && python3 -m ruff format --check exorun
