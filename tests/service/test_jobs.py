"""How a job reads in its status (service.jobs.describe_job), on a real Redis with real RQ jobs."""

import uuid

from rq import Queue
from rq.job import Job

from service.jobs import describe_job, record_stop


def test_a_queued_job_the_service_stops_reads_stopped(redis_server):
    """A training cancelled while still queued (its well deleted) reads as the README says of
    any job the service stops: status and stage ``stopped``, with the reason, and no end time
    it never had; a queued job has none either."""
    redis = redis_server.client()
    queue = Queue(f"test-no-worker-{uuid.uuid4().hex[:8]}", connection=redis)
    job = queue.enqueue("builtins.print", "never run", meta={"progress": {"fraction": 0.0, "stage": "queued"}})
    queued = describe_job(Job.fetch(job.id, connection=redis))
    assert queued["status"] == "queued" and queued["ended_at"] is None and queued["error"] is None
    record_stop(redis, job.id, "stopped: its well was deleted", 60)
    job.cancel()
    stopped = describe_job(Job.fetch(job.id, connection=redis))
    assert stopped["status"] == "stopped" and stopped["progress"] == {"fraction": 0.0, "stage": "stopped"}
    assert stopped["error"] == {"type": "JobStopped", "message": "stopped: its well was deleted"}
