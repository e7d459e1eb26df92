# An OpenAI-compatible server (vLLM, llama.cpp server, Ollama's /v1):
# POST {base_url}/chat/completions with response_format json_schema and image parts.
#   vllm serve Qwen/Qwen2.5-VL-7B-Instruct --port 8000
defaults:
  - ollama
  - _self_
_target_: exorun.interpret.vlm.OpenAICompatSettings
kind: openai_compat
name: Qwen/Qwen2.5-VL-7B-Instruct
base_url: http://127.0.0.1:8000/v1
api_key_env: OPENAI_API_KEY   # sent as a Bearer token when this environment variable is set
