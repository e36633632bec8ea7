# The SAGE image: one image runs every service, chosen by the command (`sage run NAME`).
#
# Two variants from one file, picked with the build argument VARIANT (docker-compose.yml sets it):
#   cpu  (default)  the whole stack on the sim backends: torch's CPU wheels and open3d-cpu.
#   cuda            torch's CUDA wheels from PyPI (they bring the CUDA runtime with them, so the host
#                   needs only the NVIDIA driver and the NVIDIA Container Toolkit), Open3D's CUDA build
#                   for the memory's TSDF (device CUDA:0) and NVML for sage_gpu_memory_bytes{kind=process}.
#
#   docker build -f deploy/Dockerfile -t sage:cpu .
#   docker build -f deploy/Dockerfile --build-arg VARIANT=cuda -t sage:cuda .
#
# Only the files listed in deploy/Dockerfile.dockerignore enter the build context (not .venv).
ARG VARIANT=cpu
ARG PYTHON_IMAGE=python:3.11-slim-bookworm

FROM ${PYTHON_IMAGE} AS base
# libusb and libgl: Open3D; libgomp: torch and Open3D on the CPU; libglib: OpenCV (ultralytics).
RUN apt-get update \
    && apt-get install -y --no-install-recommends libusb-1.0-0 libgl1 libglib2.0-0 libgomp1 \
    && rm -rf /var/lib/apt/lists/*
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONUNBUFFERED=1 \
    HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1 MPLBACKEND=Agg YOLO_CONFIG_DIR=/tmp/ultralytics
WORKDIR /opt/sage
COPY pyproject.toml constraints.txt ./
# The runtime dependencies of pyproject.toml, pinned by constraints.txt, get layers of their own: a change
# to the code does not reinstall torch.
RUN python -c "import tomllib; \
print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" > requirements.txt

FROM base AS deps-cpu
# PyTorch's CPU wheel index keeps the image free of the CUDA libraries (the PyPI wheels work too, at
# about 5 GB more). Only torch and torchvision come from it, at constraints.txt's versions and with
# --no-deps: that index mirrors few versions of their dependencies, so resolving those there fails.
# Their dependencies (sympy, networkx, filelock, ...) then come from the normal index with the rest.
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
RUN pip install --no-deps --index-url "${TORCH_INDEX_URL}" \
        $(grep -E '^(torch|torchvision)==' constraints.txt) \
    && pip install -c constraints.txt -r requirements.txt

FROM base AS deps-cuda
ENV NVIDIA_VISIBLE_DEVICES=all NVIDIA_DRIVER_CAPABILITIES=compute,utility
# open3d (same version, CUDA build) replaces open3d-cpu: both install the `open3d` module.
RUN sed '/^open3d-cpu/d' requirements.txt > requirements-cuda.txt \
    && pip install -c constraints.txt -r requirements-cuda.txt open3d==0.20.0 nvidia-ml-py

FROM base AS wheel
# The package as a wheel: setup.py maps common/ and services/ to sage/common and sage/services.
COPY README.md setup.py ./
COPY src/sage ./src/sage
COPY common ./common
COPY services ./services
RUN pip wheel --no-deps --wheel-dir /wheels .

FROM deps-${VARIANT} AS app
# The code version (pyproject.toml's, passed by docker-compose.yml from .env) and revision, for
# `docker inspect`: which code a container runs.
ARG SAGE_VERSION=unknown
ARG SAGE_REVISION=unknown
LABEL org.opencontainers.image.title="sage" \
      org.opencontainers.image.description="SAGE: open-vocabulary object search services over Zenoh" \
      org.opencontainers.image.version="${SAGE_VERSION}" \
      org.opencontainers.image.revision="${SAGE_REVISION}"
# Only the installed wheel enters the image, not the source folders: in WORKDIR they would be imported in
# its place by `python -m` (the wheel is the one tree in which sage.common and sage.services sit inside sage).
# --no-deps: the dependencies are in place (and the cuda variant swapped open3d-cpu for open3d).
RUN --mount=type=bind,from=wheel,source=/wheels,target=/wheels pip install --no-deps /wheels/*.whl \
    && useradd --system --uid 10001 --create-home --home-dir /var/lib/sage sage \
    && mkdir -p /var/lib/sage/memory /var/lib/sage/secrets \
    && chown sage:sage /var/lib/sage/memory /var/lib/sage/secrets && chmod 700 /var/lib/sage/secrets
# `sage-healthcheck SERVICE`: the compose health checks (liveliness token plus health query over Zenoh).
COPY --chmod=755 deploy/healthcheck.py /usr/local/bin/sage-healthcheck
USER sage
ENTRYPOINT ["sage"]
CMD ["--help"]
