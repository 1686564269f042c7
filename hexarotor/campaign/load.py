"""A campaign, validated: its file against the schema (hexarotor.campaign.file), then the first sample of every
sweep cell with every allocation and the extremes of its fault distribution, parsed and built as the runs will be
(hexarotor.campaign.runs), so a bad value is a one-line error before any flight."""

from pathlib import Path

from hexarotor.campaign.file import Campaign, read_campaign, read_campaign_file
from hexarotor.campaign.runs import check_runs


def parse_campaign(text: str, where: str, default_name: str = "campaign", folder: Path | None = None,
                   vehicle: str | None = None) -> Campaign:
    """Validate campaign TOML `text` (`where` names it in messages; `folder` resolves a relative base path and
    swept airframe files; `vehicle` replaces the base's airframe)."""
    campaign = read_campaign(text, where, default_name, folder, vehicle)
    check_runs(campaign, where)
    return campaign


def load_campaign(name_or_path: str, vehicle: str | None = None) -> Campaign:
    """Read and validate a campaign file (a path, or the name of a shipped one in scenarios/campaigns/); `vehicle`
    (a shipped airframe or a file relative to the working folder) replaces its base scenario's airframe."""
    campaign = read_campaign_file(name_or_path, vehicle)
    check_runs(campaign, campaign.source)
    return campaign
