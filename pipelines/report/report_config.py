"""The typed settings of the offline report (conf/report.yaml): what the stage `report` renders and
what `efm report compare` flattens. The paper's numbers (`paper_reference`) are typed here too; the
sections read them as given and never mix them with this run's."""

from __future__ import annotations

from pipelines.config import ConfigSection, StageConfig

Number = int | float  # a yaml int stays an int (rendered as written), a float a float


class ContactSheet(ConfigSection):
    """A few decoded frames per dataset card (the first camera)."""

    episodes: int
    frames_per_episode: int
    thumb_height: int


class Media(ConfigSection):
    """What the page may embed."""

    max_video_mb: Number
    max_videos_per_section: int


class PaperRow(ConfigSection):
    """One row of a SHERLock table: the paper's row name, TW-IoU x100 as [mean, std] or a bare number."""

    row: str
    tw_iou: list[Number] | Number


class SherlockPaper(ConfigSection):
    """Chapter 5: Table 5.1 (YouCook2), Table 5.3 (TutorialVQA), Table 5.2 (ablations)."""

    note: str
    table_5_1: dict[str, PaperRow]
    table_5_3: dict[str, PaperRow]
    table_5_2: dict[str, PaperRow]


class Video2SkillPaper(ConfigSection):
    """Chapter 6: Table 6.1 (method -> epochs_<k> -> horizon -> [mean, standard error]), section 6.3.4."""

    note: str
    zero_shot: str
    table_6_1: dict[str, dict[str, dict[str, list[Number]]]]


class PaperPoint(ConfigSection):
    """A reference point of the paper or a peer: what was measured, the reported value, where from."""

    what: str
    value: str
    source: str


class RobogptPaper(ConfigSection):
    points: list[PaperPoint]


class PaperReference(ConfigSection):
    sherlock: SherlockPaper
    video2skill: Video2SkillPaper
    robogpt: RobogptPaper


class ReportConfig(StageConfig):
    """conf/report.yaml."""

    title: str
    datasets: list[str]  # conf/paths.yaml names of the LeRobot datasets that get a card
    contact_sheet: ContactSheet
    media: Media
    compare_files: list[str]  # metrics files (relative to reports/) that `efm report compare` flattens
    pipeline_budget_min: Number
    packages: list[str]  # whose versions Provenance lists
    paper_reference: PaperReference
