# helideck: the flight daemon and operator console, flying the built-in simulator by default.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md config.toml ./
COPY daemon ./daemon
COPY web ./web
COPY drivers ./drivers
COPY estimation ./estimation
RUN pip install --no-cache-dir .
EXPOSE 8000
# Off loopback the console requires a token for every command; it is printed at start.
CMD ["helideck", "run", "--headless", "--host", "0.0.0.0", "--port", "8000"]
