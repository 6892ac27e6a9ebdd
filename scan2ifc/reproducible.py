"""Byte-identical outputs: one fixed time for every timestamp a file format insists on.

The time is ``SOURCE_DATE_EPOCH`` (seconds since 1970, the reproducible-builds
convention) when set, else 2000-01-01T00:00:00 UTC, the IFC header's fixed
time. ZIP members (an ``.xlsx``) cannot be dated before 1980.
"""

from __future__ import annotations

import datetime
import io
import os
import re
import zipfile

#: the fixed time when SOURCE_DATE_EPOCH is not set
DEFAULT_TIME = datetime.datetime(2000, 1, 1, 0, 0, 0)


def fixed_time() -> datetime.datetime:
    """The timestamp written into outputs (naive, UTC)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if epoch:
        try:
            t = datetime.datetime.fromtimestamp(int(epoch), tz=datetime.timezone.utc).replace(tzinfo=None)
            return max(t, datetime.datetime(1980, 1, 1))
        except (ValueError, OverflowError, OSError):
            pass
    return DEFAULT_TIME


_CORE_TIMES = re.compile(rb"(<dcterms:(created|modified)[^>]*>)[^<]*(</dcterms:\2>)")


def deterministic_zip(data: bytes, core_xml: str = "docProps/core.xml") -> bytes:
    """Rewrite a ZIP (an Office file) with every member dated :func:`fixed_time` and the
    created / modified times of its ``core_xml`` set to it; member order and content otherwise kept."""
    t = fixed_time()
    stamp = t.strftime("%Y-%m-%dT%H:%M:%SZ").encode()
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            body = src.read(info.filename)
            if info.filename == core_xml:
                body = _CORE_TIMES.sub(lambda m: m.group(1) + stamp + m.group(3), body)
            member = zipfile.ZipInfo(info.filename, date_time=t.timetuple()[:6])
            member.compress_type = zipfile.ZIP_DEFLATED
            member.external_attr = 0o600 << 16
            dst.writestr(member, body)
    return out.getvalue()
