# Qwen 2.5 VL served by Ollama (thesis §3.6.7): POST /api/chat, structured output via `format`.
# Start the server: `ollama serve`; get the model: `ollama pull qwen2.5vl:7b`.
defaults:
  - rules        # the offline rules: the fallback's thresholds
  - _self_
_target_: exorun.interpret.vlm.OllamaSettings
kind: ollama
name: qwen2.5vl:7b
base_url: http://127.0.0.1:11434
allow_remote: false    # frames and speech are personal data: opt in to a non-loopback server
timeout_s: 30.0        # per HTTP request
retries: 2             # on timeouts, refused connections, HTTP 429/5xx, error replies
backoff_s: 0.25        # doubled after each retry, capped at backoff_max_s
backoff_max_s: 2.0
deadline_s: 60.0       # total time one interpretation may spend on retries
temperature: 0.0
model_seed: 0          # sampling seed sent to the server
num_predict: 256
keep_alive: 30m
image_max_side: 448    # frames are downscaled to this longer side before JPEG encoding
jpeg_quality: 85
warm_up: true          # load the model before the first participant interaction
fallback: rules        # after one failed re-ask: rules (offline interpreter) | no_change
