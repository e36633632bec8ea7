# One image for every SAGE service; the service is chosen by the command (`sage run NAME`).
FROM python:3.11-slim-bookworm
RUN apt-get update && apt-get install -y --no-install-recommends libusb-1.0-0 libgl1 libglib2.0-0 libgomp1 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/sage
COPY pyproject.toml constraints.txt README.md ./
COPY sage ./sage
COPY common ./common
COPY services ./services
RUN pip install --no-cache-dir -c constraints.txt .
ENV HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1 MPLBACKEND=Agg YOLO_CONFIG_DIR=/tmp/ultralytics
ENTRYPOINT ["sage"]
