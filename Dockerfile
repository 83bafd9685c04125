# helideck: the flight daemon, its REST API and the operator console, flying the built-in simulator by default.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md config.toml ./
COPY daemon ./daemon
COPY web ./web
COPY drivers ./drivers
COPY estimation ./estimation
RUN pip install --no-cache-dir .
EXPOSE 8000
# Console and API on every interface. Off loopback every /api call needs the token printed at start
# (or set [web] token); a container has no gamepad. Fly a real drone with: docker run ... helideck run --drone HOST ...
CMD ["helideck", "run", "--host", "0.0.0.0", "--port", "8000", "--no-gamepad"]
