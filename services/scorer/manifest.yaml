service: scorer
description: >-
  Image-text cosine similarity of the newest RGB frame with the current prompts (target and optional
  zero-shot value-map prompt), one value per prompt with the frame's pose and stamp (thesis 3.2).
  Backends: blip2 (BLIP-2 ITC, max over Q-Former queries) or sim (sensor model on the simulator's truth).
inputs:
  - name: rgbd
    key: sage/<robot>/sensors/rgbd
    message: sage.RGBDFrame
    description: newest frame only (latest wins); the sim backend needs its truth field
  - name: prompt
    key: sage/<robot>/task/prompt
    message: sage.TaskPrompt
    latched: true
    description: current target prompt and optional zero-shot prompt
outputs:
  - name: similarity
    key: sage/<robot>/scorer/similarity
    message: sage.Similarity
    description: one cosine similarity per prompt, with the frame's camera pose, stamp and seq
config:
  backend: {default: sim, description: sim (sensor model) or blip2 (real model)}
  rate_hz: {default: 10.0, description: scoring loop rate}
  device: {default: cpu, description: cuda runs the model on the GPU when one is present}
  max_prompts: {default: 8, description: prompts scored per frame at most}
  max_prompt_chars: {default: 256, description: longest accepted prompt}
  min_image_px: {default: 16, description: smallest accepted image side}
  blip2.model_path: {default: null, description: folder with a saved Blip2ForImageTextRetrieval and its processor; empty means the Hugging Face cache entry of hf_model_id}
  blip2.hf_model_id: {default: Salesforce/blip2-itm-vit-g, description: Hugging Face model id looked up in the local cache (never downloaded at run time)}
  blip2.dtype: {default: auto, description: weights dtype; auto is float16 on CUDA and float32 on the CPU}
  blip2.max_text_tokens: {default: 35, description: text token budget; LAVIS truncates ITC text at 35 tokens}
  sim.seed: {default: 0, description: noise seed; the frame's content picks the stream}
  sim.centre_sigma_fraction_of_half_diagonal: {default: 0.5, description: 'width of the centre weighting, as a fraction of the half image diagonal'}
  sim.share_exponent: {default: 0.5, description: pixel shares enter the mix raised to this power}
  sim.background_text: {default: walls and floor, description: what pixels of no labelled instance show}
  sim.room_weight: {default: 0.25, description: weight of the embedding of the room type in view}
  sim.noise_std: {default: 0.6, description: norm scale of the Gaussian noise}
  sim.similarity_offset: {default: -0.05, description: reported value at cosine 0}
  sim.similarity_gain: {default: 0.6, description: reported value per unit cosine}
