"""The study's published results, fetched at a pinned commit and checked byte for byte.

The authors' repository (github.com/ADA-research/combined_hpo_and_reward_shaping) states no
licence, so hpo-rs does not ship these files; `make published-data` downloads them into a
git-ignored folder, verifies every SHA-256 below and writes each file atomically, so a torn or
altered download never reaches the tables.
"""

from __future__ import annotations

import hashlib
import logging
import urllib.request
from pathlib import Path

from analysis.files import write_atomic

log = logging.getLogger(__name__)

COMMIT = "0012b924873a42c3b9a9d0c9766f0b0f92d767aa"
URL = (
    "https://raw.githubusercontent.com/ADA-research/combined_hpo_and_reward_shaping/"
    f"{COMMIT}/experimental_results"
)
# `sha256sum` of each file at COMMIT (the layout `sha256sum -c` reads)
SHA256SUMS = """
7d4a26926e97a677a3fd3e99f1648b2c718247b479d4cc862273f1c120879140  optimisation_experiments/optimisation_evaluation_results.csv
5c896c0f8ee895d2e39eb1723fd06a93e3d458d5d54b93a82201b2e481b13ed3  optimisation_experiments/optimisation_incumbent_data.csv
10294a3fe899d00afbeec53614a1ef4947cd87c4cbaf1cad9d1dae3191f1ebed  landscape_analysis/gae-lambda_angle_weight.csv
9be47cdaed0be6cdf1b3dbe4cf1dd4dfa480e444caa386a0acd0f0db7c791a9c  landscape_analysis/gae-lambda_distance-weight.csv
b7277ade9ebf7830bdc3fb0f7944b4a986ec9d43770f8eff3d6c5cd73b3363ef  landscape_analysis/gae-lambda_velocity-weight.csv
3209c8c62f368bd781329adf6b96332326d20de84375178fafc1c9a2de4a3dea  landscape_analysis/gamma_angle-weight.csv
d26611549bdf6f5dd7024689c202170c9b54d11b07f8bf209cc9834e046143e7  landscape_analysis/gamma_distance-weight.csv
1aa43177889699ef17bd9d35d58ccd6284f33e7e7292e0d6451b230d3cfdfbf5  landscape_analysis/gamma_velocity-weight.csv
0bc5fe5db5f21bfb27fa044405af7c9e508050eaa4b94d2acef9fbadb19a8b1c  landscape_analysis/learning-rate_angle-weight.csv
0bc5fe5db5f21bfb27fa044405af7c9e508050eaa4b94d2acef9fbadb19a8b1c  landscape_analysis/learning-rate_distance-weight.csv
23c8cee047f6cf6e2cb9f3040684cbd4ef4c8f646dbf8591384c9538314d4ef0  landscape_analysis/learning-rate_velocity-weight.csv
"""
# (learning-rate_angle is byte-identical to learning-rate_distance in the published data)
FILES = {name: digest for digest, name in (line.split() for line in SHA256SUMS.split("\n") if line)}


class DownloadError(OSError):
    """A published file could not be fetched or is not the published one; names it."""


def fetch(base_url: str, out: Path, timeout_s: float = 60.0) -> list[Path]:
    """Every published file from `base_url` (https:// or file://) into `out`, verified.

    A file already there with the right checksum is kept; nothing unverified is written.
    """
    written = []
    for name, digest in FILES.items():
        target = out / name
        if target.is_file() and hashlib.sha256(target.read_bytes()).hexdigest() == digest:
            written.append(target)
            continue
        url = f"{base_url.rstrip('/')}/{name}"
        try:
            with urllib.request.urlopen(url, timeout=timeout_s) as response:
                data = response.read()
        except OSError as err:
            raise DownloadError(f"{url}: cannot download ({err})") from err
        got = hashlib.sha256(data).hexdigest()
        if got != digest:
            raise DownloadError(f"{url}: SHA-256 {got}, expected {digest}: not the published file")
        write_atomic(target, data)
        written.append(target)
        log.info("%s: verified", target)
    return written
