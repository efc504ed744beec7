# One image for every vservo process; compose picks the command per service.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends \
        libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY protocol ./protocol
COPY sim_robot ./sim_robot
COPY services ./services
COPY vservo ./vservo
RUN pip install --no-cache-dir .
ENV MUJOCO_GL=egl PYTHONUNBUFFERED=1
# Overridden per service in docker-compose.yml.
CMD ["vservo", "--help"]
